//! `DIR/report.md` and its figures, generated from the result files alone: every number
//! in the report is read from `DIR/results/` and the cells' `metrics.csv`, none is typed
//! by hand, except the paper's own published figures, which are cited where they appear.

use super::faults::FaultsResult;
use super::figures::{self, Bar, Group, Line};
use super::scaling::ScalingResult;
use super::spec::{Matrix, Spec, cell_name, trainer_name};
use super::{CellResult, Layout, ReferenceResult, cell_id, read_result};
use crate::env::Backend;
use crate::learn::infer::eval::{MeanSpread, mean_spread};
use crate::learn::train::metrics::{Column, MetricsRow};
use crate::learn::train::read_metrics;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Bricks moved in the first five minutes of testing, as the paper publishes them:
/// (lifters, trainer, bricks, where). They stand beside every scenario with that many
/// lifters (the paper's factory layout is not published, so both `paper-N` and
/// `shared-N` are readings of it).
pub const PAPER_BRICKS: &[(usize, &str, f64, &str)] = &[
    (1, "proposed", 20.0, "Fig. 6"),
    (4, "proposed", 155.0, "Fig. 7"),
    (6, "proposed", 405.0, "Fig. 8"),
    (6, "ppo", 252.0, "Fig. 8"),
    (6, "sac", 63.0, "Fig. 8"),
];

/// The paper's test: the first five minutes, 3000 steps of 0.1 s.
pub const PAPER_EVAL_STEPS: u32 = 3000;

/// `3000` steps → "5 min", `150` → "15 s".
pub fn duration(steps: u32) -> String {
    if steps.is_multiple_of(600) { format!("{} min", steps / 600) } else { format!("{:.0} s", steps as f64 / 10.0) }
}

/// What the report says about the process that ran the experiment.
pub struct RunFacts {
    pub backend: Backend,
    pub seconds: f64,
    pub notices: Vec<String>,
}

/// One row of the matrix table: a trainer (or reference policy) on a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct MatrixRow {
    pub scenario: String,
    pub policy: String,
    /// Over training seeds of each cell's eval mean (one seed, and references: over the
    /// eval seeds).
    pub bricks: MeanSpread,
    /// Collisions as events (contacts begun), and the steps on which a move was blocked.
    pub contacts: MeanSpread,
    pub blocked_steps: MeanSpread,
    /// Bricks not delivered by the end of the eval, and bricks lost (conservation: 0).
    pub bricks_left: MeanSpread,
    pub bricks_lost: i64,
    pub seeds: usize,
    /// Training decisions per second over the row's cells (references: none).
    pub decisions_per_s: Option<f64>,
}

/// `12.3 ± 0.4`
pub fn pm(m: MeanSpread) -> String {
    format!("{:.1} ± {:.1}", m.mean, m.spread)
}

/// The finished cells of the matrix, in the spec's order, and the unfinished ones' ids.
pub fn finished_cells(spec: &Spec, layout: &Layout) -> (Vec<CellResult>, Vec<String>) {
    let (mut done, mut missing) = (vec![], vec![]);
    let Some(m) = &spec.matrix else { return (done, missing) };
    let names: Vec<String> = m.trainers.iter().map(|p| trainer_name(p)).collect();
    for scenario in &m.scenarios {
        for trainer in &names {
            for &seed in &m.seeds {
                let id = cell_id(scenario, trainer, seed);
                match read_result::<CellResult>(&layout.cell_result(&id)) {
                    Some(r) => done.push(r),
                    None => missing.push(id),
                }
            }
        }
    }
    (done, missing)
}

/// The matrix table's rows, from the result files: per scenario, each trainer, then the
/// demonstrator and random.
pub fn matrix_rows(spec: &Spec, layout: &Layout) -> Vec<MatrixRow> {
    let Some(m) = &spec.matrix else { return vec![] };
    let (cells, _) = finished_cells(spec, layout);
    let mut rows = vec![];
    for scenario in &m.scenarios {
        let mut trainers: Vec<&str> = vec![];
        for c in cells.iter().filter(|c| &c.scenario == scenario) {
            if !trainers.contains(&c.trainer.as_str()) {
                trainers.push(&c.trainer);
            }
        }
        for t in trainers {
            let mine: Vec<&CellResult> = cells.iter().filter(|c| &c.scenario == scenario && c.trainer == t).collect();
            // One training seed has no spread of its own: its eval seeds' is shown.
            let over = |f: fn(&CellResult) -> MeanSpread| match mine.as_slice() {
                [one] => f(one),
                _ => mean_spread(&mine.iter().map(|c| f(c).mean).collect::<Vec<_>>()),
            };
            let (decisions, seconds) =
                mine.iter().fold((0.0, 0.0), |(d, s), c| (d + c.decisions as f64, s + c.train_seconds));
            rows.push(MatrixRow {
                scenario: scenario.clone(),
                policy: t.to_string(),
                bricks: over(|c| c.eval.bricks_delivered),
                contacts: over(|c| c.eval.contacts),
                blocked_steps: over(|c| c.eval.blocked_steps),
                bricks_left: over(|c| c.eval.bricks_left),
                bricks_lost: mine.iter().map(|c| c.eval.bricks_lost).sum(),
                seeds: mine.len(),
                decisions_per_s: Some(decisions / seconds.max(1e-9)),
            });
        }
        for policy in ["demonstrator", "random"] {
            if let Some(r) = read_result::<ReferenceResult>(&layout.reference(scenario, policy)) {
                rows.push(MatrixRow {
                    scenario: scenario.clone(),
                    policy: policy.into(),
                    bricks: r.eval.bricks_delivered,
                    contacts: r.eval.contacts,
                    blocked_steps: r.eval.blocked_steps,
                    bricks_left: r.eval.bricks_left,
                    bricks_lost: r.eval.bricks_lost,
                    seeds: r.eval.seeds.len(),
                    decisions_per_s: None,
                });
            }
        }
    }
    rows
}

/// The paper's figure for a row, if it publishes one.
pub fn paper_bricks(scenario: &str, policy: &str) -> Option<(f64, &'static str)> {
    let lifters = crate::sim::scenario::load(scenario, 0).ok()?.lifters();
    PAPER_BRICKS.iter().find(|p| p.0 == lifters && p.1 == policy).map(|p| (p.2, p.3))
}

/// The matrix table's line for a row, exactly as the report writes it; the paper's
/// figure only where the protocol is the paper's.
pub fn matrix_line(r: &MatrixRow, demonstrator: Option<f64>, comparable: bool) -> String {
    let vs = match demonstrator {
        Some(d) if d > 0.0 && r.policy != "demonstrator" => format!("{:.0} %", 100.0 * r.bricks.mean / d),
        _ => "—".into(),
    };
    let paper = paper_bricks(&r.scenario, &r.policy)
        .filter(|_| comparable)
        .map_or("—".to_string(), |(v, fig)| format!("{v:.0} ({fig})"));
    let speed = r.decisions_per_s.map_or("—".to_string(), |v| format!("{v:.0}"));
    format!(
        "| {} | {} | {} | {} | {vs} | {} | {} | {} | {} | {paper} | {speed} |",
        r.scenario,
        r.policy,
        r.seeds,
        pm(r.bricks),
        pm(r.contacts),
        pm(r.blocked_steps),
        pm(r.bricks_left),
        r.bricks_lost
    )
}

/// One line per trainer (per scenario and trainer when `scenario` is `None`), a series
/// per training seed.
fn metric_lines(layout: &Layout, cells: &[CellResult], scenario: Option<&str>, metric: Column) -> Vec<Line> {
    let mut out: Vec<Line> = vec![];
    for c in cells.iter().filter(|c| scenario.is_none_or(|s| s == c.scenario)) {
        let Ok(rows) = read_metrics(&layout.run(&cell_id(&c.scenario, &c.trainer, c.seed))) else { continue };
        let pts: Vec<(f64, f64)> =
            rows.iter().map(|r| (r.step as f64, metric(r))).filter(|p| p.1.is_finite()).collect();
        if pts.is_empty() {
            continue;
        }
        let label = if scenario.is_some() { c.trainer.clone() } else { format!("{} · {}", c.scenario, c.trainer) };
        match out.iter_mut().find(|l| l.label == label) {
            Some(l) => l.seeds.push(pts),
            None => out.push(Line { label, seeds: vec![pts] }),
        }
    }
    out
}

/// Draws every figure the results allow and returns the ones written, with captions.
fn draw_figures(spec: &Spec, layout: &Layout, rows: &[MatrixRow]) -> anyhow::Result<Vec<(String, String)>> {
    let mut written = vec![];
    let Some(m) = &spec.matrix else { return Ok(written) };
    let (cells, _) = finished_cells(spec, layout);
    for scenario in &m.scenarios {
        draw_scenario_figures(spec, layout, &cells, rows, scenario, &mut written)?;
    }
    draw_gail_figures(layout, &cells, &mut written)?;
    draw_paper_comparison(spec, layout, rows, &mut written)?;
    Ok(written)
}

/// One scenario's return curves (the paper's Figs 3–5) and bricks (Figs 6–8).
fn draw_scenario_figures(
    spec: &Spec,
    layout: &Layout,
    cells: &[CellResult],
    rows: &[MatrixRow],
    scenario: &str,
    written: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
    let name = cell_name(scenario);
    let file = format!("reward-{name}.png");
    let lines = metric_lines(layout, cells, Some(scenario), |r| r.mean_reward);
    if figures::lines(
        &layout.dir.join(&file),
        &format!("Mean episode return over training, {scenario}"),
        "mean episode return",
        &lines,
    )? {
        written.push((file, format!("Mean reward over training on {scenario} (the paper's Figs 3–5)")));
    }
    let mine: Vec<&MatrixRow> = rows.iter().filter(|r| r.scenario == scenario).collect();
    if !mine.is_empty() {
        let groups: Vec<Group> = mine
            .iter()
            .map(|r| Group {
                label: r.policy.clone(),
                bars: vec![Bar {
                    value: r.bricks.mean,
                    error: r.bricks.spread,
                    colour: match r.policy.as_str() {
                        "demonstrator" => 5,
                        "random" => 4,
                        _ => 1,
                    },
                }],
            })
            .collect();
        let file = format!("bricks-{name}.png");
        figures::bars(
            &layout.dir.join(&file),
            &format!("Bricks delivered in the first {} of testing, {scenario}", duration(spec.eval.steps)),
            "bricks per factory",
            &groups,
            &[("trained (± sd, see the table)", 1), ("demonstrator (± sd over eval seeds)", 5), ("random", 4)],
        )?;
        written.push((
            file,
            format!("Bricks in the first {} on {scenario} (the paper's Figs 6–8)", duration(spec.eval.steps)),
        ));
    }
    Ok(())
}

/// GAIL's losses over training (the paper's Figs 9 and 10).
fn draw_gail_figures(layout: &Layout, cells: &[CellResult], written: &mut Vec<(String, String)>) -> anyhow::Result<()> {
    for (file, title, metric, caption) in [
        (
            "gail-loss.png",
            "GAIL loss over training",
            (|r: &MetricsRow| r.gail_loss) as Column,
            "GAIL loss (the paper's Fig. 9)",
        ),
        (
            "gail-grad-mag.png",
            "GAIL gradient-magnitude loss over training",
            |r: &MetricsRow| r.gail_grad_mag_loss,
            "GAIL grad-mag loss (the paper's Fig. 10)",
        ),
    ] {
        let lines = metric_lines(layout, cells, None, metric);
        if figures::lines(&layout.dir.join(file), title, "loss", &lines)? {
            written.push((file.to_string(), caption.to_string()));
        }
    }
    Ok(())
}

/// The paper's published bricks beside ours, where the protocol is the paper's.
fn draw_paper_comparison(
    spec: &Spec,
    layout: &Layout,
    rows: &[MatrixRow],
    written: &mut Vec<(String, String)>,
) -> anyhow::Result<()> {
    // The paper counts the first five minutes; other protocols are not comparable.
    let comparable = spec.eval.steps == PAPER_EVAL_STEPS;
    let mut pairs = vec![];
    for r in rows.iter().filter(|_| comparable) {
        if let Some((v, _)) = paper_bricks(&r.scenario, &r.policy) {
            pairs.push(Group {
                label: format!("{} {}", r.scenario, r.policy),
                bars: vec![
                    Bar { value: v, error: 0.0, colour: 0 },
                    Bar { value: r.bricks.mean, error: r.bricks.spread, colour: 1 },
                ],
            });
        }
    }
    if !pairs.is_empty() {
        let file = "paper-vs-lifters.png";
        figures::bars(
            &layout.dir.join(file),
            "Bricks in the first 5 min of testing: the paper's published figures and ours",
            "bricks per factory",
            &pairs,
            &[("the paper (Figs 6–8)", 0), ("lifters (± sd, see the table)", 1)],
        )?;
        written.push((file.into(), "The paper's bricks beside ours".into()));
    }
    Ok(())
}

/// The git revision this binary was built from (`build.rs`).
pub const REVISION: &str = env!("LIFTERS_REVISION");

fn machine(backend: Backend) -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let adapter = match backend {
        Backend::Cpu => "CPU path (no GPU used)".to_string(),
        Backend::Gpu => crate::env::gpu_context().map_or_else(|e| format!("GPU unavailable: {e}"), |c| c.describe()),
    };
    format!("{cores} cores ({cpu}), {}, backend {:?}: {adapter}", std::env::consts::OS, backend)
}

fn hms(seconds: f64) -> String {
    let s = seconds.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m{:02}s", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// Writes the figures and `report.md` (atomically) from the result files.
pub fn write(spec: &Spec, layout: &Layout, facts: &RunFacts) -> anyhow::Result<PathBuf> {
    let rows = matrix_rows(spec, layout);
    let figures = draw_figures(spec, layout, &rows)?;
    let (cells, missing) = finished_cells(spec, layout);
    let mut md = String::new();
    let w = &mut md;
    write_header(w, spec, &cells, facts)?;
    if let Some(m) = &spec.matrix {
        write_matrix(w, spec, m, &rows, &cells, &missing)?;
    }
    if !figures.is_empty() {
        writeln!(w, "\n## Figures\n")?;
        for (file, caption) in &figures {
            writeln!(w, "**{caption}**\n\n![{caption}]({file})\n")?;
        }
    }
    if let Some(f) = read_result::<FaultsResult>(&layout.faults()) {
        figures::faults(&layout.dir.join("faults.png"), &f)?;
        write_faults(w, &f, layout.dir.join("faults.gif").exists())?;
    }
    if let Some(s) = read_result::<ScalingResult>(&layout.scaling()).filter(|s| !s.rows.is_empty()) {
        figures::scaling(&layout.dir.join("scaling.png"), &s)?;
        write_scaling(w, &s)?;
    }
    write_commands(w, spec, layout)?;
    if !facts.notices.is_empty() {
        writeln!(w, "\n## Notices of the last process\n")?;
        for n in &facts.notices {
            writeln!(w, "- {n}")?;
        }
    }
    let path = layout.report();
    crate::learn::data::binfile::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

/// The title and where the numbers come from: revisions, machine, times, protocol.
fn write_header(w: &mut String, spec: &Spec, cells: &[CellResult], facts: &RunFacts) -> anyhow::Result<()> {
    writeln!(w, "# Experiment `{}`\n", spec.name)?;
    writeln!(
        w,
        "Generated by `lifters experiment` from the files in this folder; every number below is read from \
         `results/` and the runs' `metrics.csv`, except the paper's published figures, cited by figure.\n"
    )?;
    let mut revisions: Vec<&str> = cells.iter().map(|c| c.revision.as_str()).collect();
    revisions.sort_unstable();
    revisions.dedup();
    writeln!(w, "- git revision of the binary that wrote this report: {REVISION}")?;
    if !revisions.is_empty() {
        writeln!(w, "- git revisions of the binaries that computed its cells: {}", revisions.join(", "))?;
        let summed: f64 = cells.iter().map(|c| c.train_seconds + c.eval_seconds).sum();
        writeln!(w, "- the cells' wall time, training and evaluation summed: {}", hms(summed))?;
    }
    writeln!(w, "- machine: {}", machine(facts.backend))?;
    writeln!(w, "- wall time of the last `lifters experiment` process: {}", hms(facts.seconds))?;
    writeln!(
        w,
        "- eval protocol: {} seeds × {} steps ({:.0} s) on one factory each, sampled actions\n",
        spec.eval.seeds,
        spec.eval.steps,
        spec.eval.steps as f64 / 10.0
    )?;
    Ok(())
}

/// The matrix's table, one row per scenario and policy, and its cells one by one.
fn write_matrix(
    w: &mut String,
    spec: &Spec,
    m: &Matrix,
    rows: &[MatrixRow],
    cells: &[CellResult],
    missing: &[String],
) -> anyhow::Result<()> {
    writeln!(w, "## Matrix\n")?;
    writeln!(
        w,
        "{} scenarios × {} trainers × {} seeds, {} decisions per run, {} factories. Bricks, contacts (collisions as \
         events: a contact counts once, however long it lasts), blocked steps, the bricks not delivered by the end (left on \
         the floor or carried) and the bricks lost (spawned but neither delivered, left nor retired: 0 unless a \
         rule loses one; summed over the seeds) per factory in the eval protocol; ± is the sample standard deviation over the training seeds (of each seed's mean over the \
         eval seeds), or over the eval seeds for a single training seed and for the reference policies. The paper's \
         figures are shown when the protocol is its own (the first 5 minutes).\n",
        m.scenarios.len(),
        m.trainers.len(),
        m.seeds.len(),
        m.max_steps.0,
        m.factories
    )?;
    writeln!(
        w,
        "| scenario | policy | seeds | bricks | of demonstrator | contacts | blocked steps | bricks left | bricks lost | paper's bricks | train decisions/s |"
    )?;
    writeln!(w, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")?;
    for r in rows {
        let demo = rows.iter().find(|d| d.scenario == r.scenario && d.policy == "demonstrator").map(|d| d.bricks.mean);
        writeln!(w, "{}", matrix_line(r, demo, spec.eval.steps == PAPER_EVAL_STEPS))?;
    }
    if !missing.is_empty() {
        writeln!(w, "\nNot finished (left out above): {}.", missing.join(", "))?;
    }
    writeln!(w, "\n### Cells\n")?;
    writeln!(
        w,
        "| cell | decisions | train wall | decisions/s | bricks (eval seeds) | contacts | blocked steps | eval wall |"
    )?;
    writeln!(w, "| --- | --- | --- | --- | --- | --- | --- | --- |")?;
    for c in cells {
        writeln!(
            w,
            "| {} | {} | {} | {:.0} | {} | {} | {} | {} |",
            cell_id(&c.scenario, &c.trainer, c.seed),
            c.decisions,
            hms(c.train_seconds),
            c.decisions as f64 / c.train_seconds.max(1e-9),
            pm(c.eval.bricks_delivered),
            pm(c.eval.contacts),
            pm(c.eval.blocked_steps),
            hms(c.eval_seconds)
        )?;
    }
    Ok(())
}

fn write_faults(w: &mut String, f: &FaultsResult, gif: bool) -> anyhow::Result<()> {
    writeln!(w, "\n## Fault tolerance ({})\n", f.scenario)?;
    writeln!(
        w,
        "Bricks per factory in {}, mean ± sd over the eval seeds; lost = spawned − delivered − on the floor − carried − \
         retired, summed over the seeds (conservation: must be 0); orphans: the floor bricks the failed lifters owned or \
         dropped, summed over the seeds; the times are the longest over the seeds, from the first failure, seen at the \
         ends of decisions ({:.1} s): until every floor brick had an active owner again (the `assign_owners` rule does \
         it on the step of the failure, so this checks the rule), and until every orphan had been picked up.\n",
        duration(f.steps),
        f.seconds_per_decision
    )?;
    writeln!(
        w,
        "| policy | variant | bricks | vs. first variant | bricks lost | orphans | new owners after | orphans picked up after |"
    )?;
    writeln!(w, "| --- | --- | --- | --- | --- | --- | --- | --- |")?;
    // Over the seeds of a variant with a failure: the longest time, or how many seeds
    // never got there.
    let longest = |failed: bool, times: Vec<Option<f64>>| {
        let never = times.iter().filter(|t| t.is_none()).count();
        if !failed {
            "—".to_string()
        } else if never > 0 {
            format!("not within the run ({never} of the {} seeds it applies to)", times.len())
        } else {
            format!("{:.1} s", times.iter().flatten().fold(0.0f64, |a, &b| a.max(b)))
        }
    };
    for c in &f.cells {
        let lost: i64 = c.runs.iter().map(|r| r.bricks_lost).sum();
        let orphaned: u64 = c.runs.iter().map(|r| r.orphaned_at_failure).sum();
        let vs = c.bricks_vs_first_variant.map_or("—".to_string(), |v| format!("{:.0} %", 100.0 * v));
        writeln!(
            w,
            "| {} | {} | {} | {vs} | {lost} | {orphaned} | {} | {} |",
            c.policy,
            c.variant,
            pm(c.bricks_delivered),
            longest(orphaned > 0, c.runs.iter().map(|r| r.seconds_to_new_owners).collect()),
            // A seed whose failure orphaned nothing has nothing to pick up.
            longest(
                orphaned > 0,
                c.runs.iter().filter(|r| r.orphaned_at_failure > 0).map(|r| r.seconds_to_pick_orphans).collect()
            ),
        )?;
    }
    writeln!(w, "\n![cell areas over time](faults.png)")?;
    if gif {
        writeln!(w, "\n![the partition cells after a failure](faults.gif)")?;
    }
    Ok(())
}

fn write_scaling(w: &mut String, s: &ScalingResult) -> anyhow::Result<()> {
    writeln!(w, "\n## Scaling ({}-N)\n", s.family)?;
    writeln!(
        w,
        "Bricks per lifter in the eval protocol (trained policies transferred from {}); the simulator's agent-steps/s under \
         random moves and `train {}`'s decisions/s, {} factories each.\n",
        s.transferred_from, s.trainer, s.factories
    )?;
    let Some(first) = s.rows.first() else { return Ok(()) };
    let names: Vec<&str> = first.policies.iter().map(|p| p.policy.as_str()).collect();
    let head: Vec<String> = names.iter().map(|n| format!("{n}: bricks/lifter")).collect();
    writeln!(w, "| lifters | {} | simulator agent-steps/s | trainer decisions/s |", head.join(" | "))?;
    writeln!(w, "|{}", " --- |".repeat(names.len() + 3))?;
    for r in &s.rows {
        let cells: Vec<String> = r.policies.iter().map(|p| pm(p.bricks_per_lifter)).collect();
        writeln!(
            w,
            "| {} | {} | {:.0} | {:.0} |",
            r.lifters,
            cells.join(" | "),
            r.simulator_agent_steps_per_s,
            r.trainer_decisions_per_s
        )?;
    }
    writeln!(w, "\n![scaling](scaling.png)")?;
    Ok(())
}

fn write_commands(w: &mut String, spec: &Spec, layout: &Layout) -> anyhow::Result<()> {
    writeln!(w, "\n## Commands\n")?;
    writeln!(w, "The whole experiment, and the same continuing an interrupted one:\n")?;
    let out = layout.dir.display();
    writeln!(
        w,
        "```\nlifters experiment --spec <this spec> --out {out}\nlifters experiment --spec <this spec> --out {out} --resume\n```\n"
    )?;
    let Some(m) = &spec.matrix else { return Ok(()) };
    writeln!(w, "Each cell alone, as the experiment runs it:\n\n```")?;
    for scenario in &m.scenarios {
        for path in &m.trainers {
            let trainer = trainer_name(path);
            for &seed in &m.seeds {
                let id = cell_id(scenario, &trainer, seed);
                writeln!(
                    w,
                    "lifters train --config {} --scenario {scenario} --run-id {id} --runs-dir {} --factories {} --seed {seed}",
                    display(&layout.cell_config(&trainer, scenario)),
                    display(&layout.runs()),
                    m.factories
                )?;
                writeln!(
                    w,
                    "lifters eval --run {} --seeds {} --steps {} --json",
                    display(&layout.run(&id)),
                    spec.eval.seeds,
                    spec.eval.steps
                )?;
            }
        }
    }
    writeln!(w, "```")?;
    Ok(())
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::faults::{FaultCell, FaultRun};

    fn run(seed: u32, orphans: u64, picked: Option<f64>) -> FaultRun {
        FaultRun {
            seed,
            bricks_delivered: 10,
            bricks_lost: 0,
            orphaned_at_failure: orphans,
            seconds_to_new_owners: Some(0.5),
            seconds_to_pick_orphans: picked,
        }
    }

    /// The orphans' column counts only the seeds whose failure orphaned bricks: one that
    /// orphaned none has nothing to pick up, while one that left an orphan is reported.
    #[test]
    fn orphans_are_timed_over_the_seeds_that_had_some() {
        let table = |runs: Vec<FaultRun>| {
            let cell = FaultCell {
                policy: "demonstrator".into(),
                variant: "1 fails".into(),
                runs,
                bricks_delivered: MeanSpread { mean: 10.0, spread: 0.0 },
                bricks_vs_first_variant: Some(1.0),
                areas: vec![],
            };
            let f =
                FaultsResult { scenario: "shared-6".into(), steps: 3000, seconds_per_decision: 0.5, cells: vec![cell] };
            let mut w = String::new();
            write_faults(&mut w, &f, false).unwrap();
            w.lines().find(|l| l.starts_with("| demonstrator")).unwrap().to_string()
        };
        let picked = table(vec![run(0, 3, Some(28.5)), run(1, 0, None), run(2, 2, Some(41.5))]);
        assert!(picked.ends_with("| 0.5 s | 41.5 s |"), "{picked}");
        let left = table(vec![run(0, 3, Some(28.5)), run(1, 0, None), run(2, 2, None)]);
        assert!(left.ends_with("| not within the run (1 of the 2 seeds it applies to) |"), "{left}");
    }
}
