//! `lifters experiment` end to end: the smoke spec's report against the eval JSON, a
//! SIGKILL and `--resume`, a damaged cell, a checkpoint resumed, and the fault and scaling
//! measurements.

use crate::support::{lifters, scratch};
use lifters::experiment::faults::FaultsResult;
use lifters::experiment::scaling::ScalingResult;
use lifters::experiment::{CellResult, ExperimentOptions, ReferenceResult, read_result, run};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn options(spec: &Path, out: &Path) -> ExperimentOptions {
    ExperimentOptions {
        spec: spec.to_path_buf(),
        out: Some(out.to_path_buf()),
        resume: false,
        jobs: 1,
        backend: lifters::env::Backend::Cpu,
        show_progress: false,
    }
}

/// The files a report links to (`](file)`).
fn linked_files(report: &str) -> Vec<String> {
    report.split("](").skip(1).map(|rest| rest[..rest.find(')').unwrap()].to_string()).collect()
}

/// Starts `lifters experiment` and kills it with SIGKILL as soon as `ready` holds.
fn kill_when(spec: &Path, out: &Path, ready: impl Fn() -> bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_lifters"))
        .args(["experiment", "--spec", spec.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !ready() {
        assert!(started.elapsed() < Duration::from_secs(120), "the experiment never reached the point to kill it");
        assert!(child.try_wait().unwrap().is_none(), "the experiment ended before it could be killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
}

fn decode_png(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (info.width, info.height)
}

fn gif_frames(path: &Path) -> usize {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let mut n = 0;
    while d.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    n
}

/// The rows of the report's first table (the matrix), as cells.
fn matrix_table(report: &str) -> Vec<Vec<String>> {
    let start = report.find("| scenario | policy |").expect("the matrix table");
    report[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

fn pm(mean: f64, spread: f64) -> String {
    format!("{mean:.1} ± {spread:.1}")
}

#[test]
fn the_smoke_experiment_writes_every_file_and_its_table_equals_the_eval_json() {
    let dir = scratch("experiment-smoke");
    let out = dir.join("smoke");
    let spec = Path::new("configs/experiments/smoke.yaml");
    let r = run(&options(spec, &out)).unwrap();
    assert_eq!(r.kept, 0);
    let report = std::fs::read_to_string(&r.report).unwrap();
    let revision = lifters::experiment::report::REVISION;
    assert!(report.contains(&format!("computed its cells: {revision}\n")), "{report}");
    assert!(report.contains("the cells' wall time, training and evaluation summed: "), "{report}");
    let files = linked_files(&report);
    for f in
        ["reward-shared-1.png", "bricks-shared-6.png", "gail-loss.png", "gail-grad-mag.png", "paper-vs-lifters.png"]
    {
        assert!(files.iter().any(|x| x == f), "the report does not show {f}");
    }
    for f in &files {
        let (w, h) = decode_png(&out.join(f));
        assert!(w >= 600 && h >= 400, "{f} is {w}×{h}");
    }
    // 3 scenarios × (3 trainers + demonstrator + random).
    let table = matrix_table(&report);
    assert_eq!(table.len(), 15, "{table:?}");
    for row in &table {
        let (scenario, policy) = (&row[0], &row[1]);
        let want = match policy.as_str() {
            "demonstrator" | "random" => {
                let r: ReferenceResult =
                    read_result(&out.join(format!("results/references/{scenario}-{policy}.json"))).unwrap();
                (
                    pm(r.eval.bricks_delivered.mean, r.eval.bricks_delivered.spread),
                    pm(r.eval.contacts.mean, r.eval.contacts.spread),
                    pm(r.eval.blocked_steps.mean, r.eval.blocked_steps.spread),
                )
            }
            _ => {
                let c: CellResult =
                    read_result(&out.join(format!("results/cells/{scenario}-{policy}-s0.json"))).unwrap();
                (
                    pm(c.eval.bricks_delivered.mean, c.eval.bricks_delivered.spread),
                    pm(c.eval.contacts.mean, c.eval.contacts.spread),
                    pm(c.eval.blocked_steps.mean, c.eval.blocked_steps.spread),
                )
            }
        };
        assert_eq!((&row[3], &row[5], &row[6]), (&want.0, &want.1, &want.2), "{scenario} {policy}: report row {row:?}");
    }
    // And the stored evaluation is what `lifters eval` says of the cell's policy.
    let cell = out.join("runs/shared-4-proposed-s0");
    let e = lifters(&["eval", "--run", cell.to_str().unwrap(), "--seeds", "2", "--json"]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let printed: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
    let stored: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("results/cells/shared-4-proposed-s0.json")).unwrap()).unwrap();
    assert_eq!(printed["seeds"], stored["eval"]["seeds"], "eval JSON vs the experiment's");

    // Damage a finished cell: --resume reruns it alone and says so.
    std::fs::remove_file(out.join("runs/shared-1-ppo-s0/metrics.csv")).unwrap();
    let mut o = options(spec, &out);
    o.resume = true;
    let again = run(&o).unwrap();
    assert_eq!((again.done, again.kept), (1, r.done - 1), "only the damaged cell is redone");
    let report = std::fs::read_to_string(&again.report).unwrap();
    assert!(report.contains("cell shared-1-ppo-s0: its run directory is damaged"), "{report}");
    // Without --resume the folder is refused; with another spec, --resume is.
    let e = format!("{:#}", run(&options(spec, &out)).unwrap_err());
    assert!(e.contains("already holds an experiment"), "{e}");
    let other = dir.join("other.yaml");
    std::fs::write(&other, std::fs::read_to_string(spec).unwrap().replace("seeds: 2", "seeds: 3")).unwrap();
    let mut o = options(&other, &out);
    o.resume = true;
    let e = format!("{:#}", run(&o).unwrap_err());
    assert!(e.contains("the spec or a trainer config differs"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

const SMALL: &str = "name: small
matrix:
  scenarios: [paper-1]
  trainers: [configs/ppo.yaml, configs/proposed.yaml, configs/sac.yaml]
  max_steps: 16384
  factories: 4
  summary_freq: 4096
  demo_episodes: 1
  mask_unsafe_moves: false
eval:
  seeds: 1
  steps: 600
";

/// The report without its wall times and speeds, which differ from run to run.
fn timeless(report: &str) -> String {
    let report = &report[..report.find("## Notices").unwrap_or(report.len())];
    report
        .trim_end()
        .lines()
        .filter(|l| {
            !l.contains("wall time") && !l.starts_with("- notice") && !l.contains("resumed") && !l.contains("rerunning")
        })
        .map(|l| {
            if l.starts_with("| paper-") {
                let cells: Vec<&str> = l.trim_matches('|').split('|').collect();
                // Drop the timing columns: the matrix's last, the cell table's 3, 4 and 8.
                let keep: Vec<&str> = if cells.len() == 11 {
                    cells[..10].to_vec()
                } else {
                    cells.iter().enumerate().filter(|(i, _)| ![2, 3, 7].contains(i)).map(|(_, c)| *c).collect()
                };
                keep.join("|")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_killed_experiment_resumes_to_the_report_of_an_uninterrupted_one() {
    let dir = scratch("experiment-kill");
    let spec = dir.join("small.yaml");
    std::fs::write(&spec, SMALL).unwrap();
    let whole = dir.join("whole");
    let r = lifters(&["experiment", "--spec", spec.to_str().unwrap(), "--out", whole.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));

    let cut = dir.join("cut");
    // Kill it while the proposed model's cell trains, after the PPO cell has finished.
    let first = cut.join("results/cells/paper-1-ppo-s0.json");
    let training = cut.join("runs/paper-1-proposed-s0/run.json");
    kill_when(&spec, &cut, || first.exists() && training.exists());
    assert!(!cut.join("report.md").exists(), "a killed run left a report");
    assert!(!cut.join("results/cells/paper-1-proposed-s0.json").exists());
    let r = lifters(&["experiment", "--spec", spec.to_str().unwrap(), "--out", cut.to_str().unwrap(), "--resume"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("kept from before"), "{stdout}");
    let read = |d: &Path| std::fs::read_to_string(d.join("report.md")).unwrap();
    let (a, b) = (read(&whole), read(&cut));
    let cut_text = cut.display().to_string();
    let whole_text = whole.display().to_string();
    assert_eq!(timeless(&a), timeless(&b.replace(&cut_text, &whole_text)), "the resumed report differs");
    assert!(b.contains("interrupted before its first checkpoint"), "{b}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_cell_with_a_checkpoint_resumes_from_it() {
    let dir = scratch("experiment-ckpt");
    let spec = dir.join("ckpt.yaml");
    let text = SMALL
        .replace("[configs/ppo.yaml, configs/proposed.yaml, configs/sac.yaml]", "[configs/proposed.yaml]")
        .replace("max_steps: 16384", "max_steps: 49152\n  checkpoint_interval: 16384");
    std::fs::write(&spec, text).unwrap();
    let out = dir.join("out");
    let run = out.join("runs/paper-1-proposed-s0");
    kill_when(&spec, &out, || lifters::learn::train::checkpoints(&run).is_ok_and(|c| !c.is_empty()));
    let kept = lifters::learn::train::read_metrics(&run).unwrap();
    assert!(!run.join("policy.bin").exists(), "killed too late to test a resume");
    let r = lifters(&["experiment", "--spec", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rows = lifters::learn::train::read_metrics(&run).unwrap();
    let steps: Vec<u64> = rows.iter().map(|r| r.step).collect();
    assert_eq!(steps.last(), Some(&49152), "{steps:?}");
    let csv = |r: &[lifters::learn::train::metrics::MetricsRow]| r.iter().map(|x| x.csv()).collect::<Vec<_>>();
    let before: Vec<_> = kept.iter().filter(|r| r.step <= 16384).cloned().collect();
    assert_eq!(csv(&rows[..before.len()]), csv(&before), "the rows before the checkpoint changed");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("cell paper-1-proposed-s0: resumed from its checkpoint"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn faults_conserve_bricks_and_the_failed_lifters_bricks_get_new_owners_and_scaling_is_measured() {
    let dir = scratch("experiment-faults");
    let spec = dir.join("faults.yaml");
    std::fs::write(
        &spec,
        "name: f
eval:
  seeds: 1
  steps: 3000
faults:
  scenario: paper-6
  policies: [demonstrator]
  variants:
    - name: no fault
    - name: lifter 2 fails at minute 1
      faults: [{lifter: 2, step: 600}]
    - name: lifter 2 fails at minute 1, repaired at minute 3
      faults: [{lifter: 2, step: 600, repair_after: 1200}]
scaling:
  lifters: [6, 16]
  policies: [demonstrator, random]
  factories: 2
  timed_decisions: 20
  trainer: configs/ppo.yaml
  train_decisions: 2048
",
    )
    .unwrap();
    let out = dir.join("out");
    let r = run(&options(&spec, &out)).unwrap();
    let f: FaultsResult = read_result(&out.join("results/faults.json")).unwrap();
    assert_eq!(f.cells.len(), 3);
    for c in &f.cells {
        for run in &c.runs {
            assert_eq!(run.bricks_lost, 0, "{} lost bricks", c.variant);
        }
    }
    assert_eq!(f.cells[0].runs[0].seconds_to_new_owners, None, "no failure, no reassignment");
    assert_eq!(f.cells[0].runs[0].seconds_to_pick_orphans, None);
    for c in &f.cells[1..] {
        let run = &c.runs[0];
        assert!(run.orphaned_at_failure > 0, "{}: the failed lifter owned no floor brick", c.variant);
        // assign_owners hands its bricks on at the step of the failure: seen at the end of
        // that decision.
        assert_eq!(run.seconds_to_new_owners, Some(f.seconds_per_decision), "{}", c.variant);
        let picked = run.seconds_to_pick_orphans.expect("its orphans were picked up within the run");
        assert!(picked > f.seconds_per_decision, "{}: orphans picked up after {picked} s", c.variant);
        assert!(c.bricks_delivered.mean > 0.0);
    }
    // Five lifters do less than six, and the failed lifter's cell is shared out (area 0).
    assert!(f.cells[1].bricks_delivered.mean < f.cells[0].bricks_delivered.mean);
    let after = &f.cells[1].areas[f.cells[1].areas.len() - 1];
    assert_eq!(after[2], 0.0, "the failed lifter still has a cell: {after:?}");
    assert!(f.cells[2].areas.last().unwrap()[2] > 0.0, "the repaired lifter has no cell again");
    decode_png(&out.join("faults.png"));
    assert!(gif_frames(&out.join("faults.gif")) > 10);

    let s: ScalingResult = read_result(&out.join("results/scaling.json")).unwrap();
    assert_eq!(s.rows.iter().map(|r| r.lifters).collect::<Vec<_>>(), vec![6, 16]);
    for row in &s.rows {
        assert!(row.policies[0].bricks_per_lifter.mean > row.policies[1].bricks_per_lifter.mean, "{row:?}");
        assert!(row.simulator_agent_steps_per_s > 0.0 && row.trainer_decisions_per_s > 0.0, "{row:?}");
    }
    decode_png(&out.join("scaling.png"));
    let report = std::fs::read_to_string(&r.report).unwrap();
    assert!(report.contains("## Fault tolerance") && report.contains("## Scaling"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_spec_is_one_line_naming_it_before_anything_runs() {
    let dir = scratch("experiment-bad");
    let spec = dir.join("bad.yaml");
    std::fs::write(&spec, SMALL.replace("paper-1", "paper-9")).unwrap();
    let out = dir.join("out");
    let r = lifters(&["experiment", "--spec", spec.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("matrix.scenarios: paper-9") && e.trim().lines().count() == 1, "{e}");
    assert!(!out.exists(), "a bad spec created its folder");
    // A folder of other files is not taken over (its runs/ would look like broken cells).
    std::fs::create_dir_all(out.join("runs/mine")).unwrap();
    std::fs::write(&spec, SMALL).unwrap();
    let e = format!("{:#}", run(&options(&spec, &out)).unwrap_err());
    assert!(e.contains("is not empty and holds no experiment"), "{e}");
    assert!(out.join("runs/mine").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
