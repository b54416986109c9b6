//! `lifters bench`: agent-steps per second over a grid of factory counts and sizes.

use crate::cli::choice::choice;
use clap::{Arg, ArgAction, ArgMatches, Command};
use lifters::env::Backend;
use lifters::gpu::kernels::ArraySizes;
use lifters::gpu::resident::{ResidentActions, kernel_split};
use lifters::gpu::{GpuLayout, GpuOptions, GpuVecEnv, LAYOUT_CHOICES, LayoutChoice};
use lifters::sim::scenario::{self, Scenario};
use lifters::sim::vecenv::{Actions, VecEnv, random_actions};
use serde::Serialize;
use serde::ser::SerializeMap as _;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    #[arg(long, value_parser = choice::<Backend>(), default_value = "cpu")]
    pub backend: Backend,
    /// Seconds of stepping per configuration (after one warm-up step).
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    /// Lifter counts to measure (each maps to paper-1, paper-4, paper-6 or factory-N).
    #[arg(long, value_delimiter = ',')]
    pub lifters: Option<Vec<usize>>,
    /// Factory counts to measure.
    #[arg(long, value_delimiter = ',')]
    pub factories: Option<Vec<usize>>,
    /// GPU only: keep the actions on the device and submit `--per-submit` decisions at a
    /// time, reading nothing back, so that the kernels are what is timed; then print
    /// each kernel's share of a decision (from GPU timestamps, where the adapter has them).
    #[arg(long)]
    pub resident: bool,
    /// Decisions per submission with `--resident`.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub per_submit: u32,
    #[command(flatten)]
    pub layout: Layout,
    /// Print the GPU layout flags, one a line, and exit: the flag's word, the option and
    /// value it selects (`option=value`), the kernel it changes most and what it does in
    /// a few words, separated by tabs (`benches/gpu-check.sh` runs a mode of each).
    #[arg(long)]
    pub list_gpu_layouts: bool,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// How the GPU path lays its kernels out, with `--resident`: a flag for each choice of
/// `LAYOUT_CHOICES` (`lifters::gpu::options`), made from that table so that an option
/// added there needs no edit here; each is measured against the default in
/// `benches/gpu-check.sh`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Layout(pub GpuLayout);

impl Layout {
    /// The help of `c`'s flag: its line, and the field it sets.
    fn help(c: &LayoutChoice) -> String {
        let timing = if c.timing_only { ", timing only (the observations are wrong)" } else { "" };
        let field = c.option.replace('-', "_");
        let value = if c.value == "on" { String::new() } else { format!(": {}", c.value) };
        format!("With `--resident`{timing}: {} (`GpuLayout::{field}`{value})", c.doc)
    }
}

impl clap::Args for Layout {
    fn augment_args(cmd: Command) -> Command {
        LAYOUT_CHOICES.iter().fold(cmd, |cmd, c| {
            let rivals = LAYOUT_CHOICES.iter().filter(|o| o.option == c.option && o.flag != c.flag).map(|o| o.flag);
            cmd.arg(
                Arg::new(c.flag)
                    .long(c.flag)
                    .action(ArgAction::SetTrue)
                    .help(Layout::help(c))
                    .conflicts_with_all(rivals),
            )
        })
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

impl clap::FromArgMatches for Layout {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        let mut layout = GpuLayout::default();
        for c in LAYOUT_CHOICES.iter().filter(|c| m.get_flag(c.flag)) {
            (c.set)(&mut layout);
        }
        Ok(Layout(layout))
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(m)?;
        Ok(())
    }
}

/// In the JSON report: each flag's word in snake_case, `true` where given.
impl Serialize for Layout {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(LAYOUT_CHOICES.len()))?;
        for c in LAYOUT_CHOICES {
            map.serialize_entry(&c.flag.replace('-', "_"), &(c.is_set)(&self.0))?;
        }
        map.end()
    }
}

#[derive(Serialize, Debug, Clone)]
pub struct BenchRow {
    pub scenario: String,
    pub lifters: usize,
    pub factories: usize,
    /// Decisions timed (each `decision_period` simulated steps).
    pub decisions: u32,
    pub decision_period: u32,
    /// Median over the timed decisions of (agents × decision_period / decision time):
    /// simulated agent-steps per second, observations included.
    pub agent_steps_per_s: f64,
    /// The same median in agent decisions per second.
    pub decisions_per_s: f64,
    /// With `--resident`, where the adapter has timestamp queries: GPU seconds per
    /// decision of each kernel, in step order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel_seconds: Option<KernelSeconds>,
    /// With `--stage-obs-stores`: lifters a workgroup of the pass that stages the
    /// observations, as this device's workgroup memory allows (`ArraySizes::staged_obs_rows`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub staged_obs_rows: Option<u32>,
    /// With `--resident`: whether the lanes of a subgroup shared their loads
    /// (`ArraySizes::subgroup_loads`: the device has subgroups and `--plain-loads` is off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subgroup_loads: Option<bool>,
    /// With `--resident`: how many of the scenario's arrays were bound as uniform
    /// buffers (`ArraySizes::uniform_scene`; none with `--scene-storage`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uniform_scene_arrays: Option<u32>,
}

#[derive(Serialize, Debug, Clone)]
pub struct BenchReport {
    pub backend: String,
    /// The GPU adapter, for the GPU backend.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
    pub threads: usize,
    /// Whether the GPU rows were measured device-resident (`--resident`).
    pub resident: bool,
    /// The layout flags, each `true` where given.
    #[serde(flatten)]
    pub layout: Layout,
    pub rows: Vec<BenchRow>,
}

/// The scenario a lifter count is measured on.
pub fn scenario_for(lifters: usize) -> String {
    match lifters {
        1 | 4 | 6 => format!("paper-{lifters}"),
        n => format!("factory-{n}"),
    }
}

/// Steps `env` under random actions for about `seconds`, returning (decisions stepped,
/// median simulated agent-steps per second).
pub fn measure(env: &mut dyn VecEnv, seconds: f64) -> anyhow::Result<(u32, f64)> {
    let s = env.scenario().clone();
    let agents = env.factories() * s.lifters();
    let agent_steps = (agents * s.params.decision_period as usize) as f64;
    let mut actions = vec![0u32; agents];
    random_actions(&s, env.factories(), 0, &mut actions);
    env.step(Actions::Discrete(&actions))?;
    env.observations()?;
    let mut t = 1;
    median_rate(seconds, agent_steps, || {
        random_actions(&s, env.factories(), t, &mut actions);
        t += 1;
        env.step(Actions::Discrete(&actions))?;
        // Observations included: on the GPU this waits for the step to finish.
        env.observations()?;
        Ok(())
    })
}

/// Times `step` (which does `work` agent-steps) at least 3 times and for about `seconds`:
/// (times run, median agent-steps per second).
fn median_rate(seconds: f64, work: f64, mut step: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<(u32, f64)> {
    let mut rates = vec![];
    let start = Instant::now();
    while rates.len() < 3 || (start.elapsed().as_secs_f64() < seconds && rates.len() < 10_000) {
        let t0 = Instant::now();
        step()?;
        rates.push(work / t0.elapsed().as_secs_f64());
    }
    rates.sort_by(f64::total_cmp);
    Ok((rates.len() as u32, rates[rates.len() / 2]))
}

/// GPU seconds per decision of each kernel, in step order.
pub type KernelSeconds = Vec<(String, f64)>;

/// [`measure`] for the device-resident step: random actions uploaded once, `per_submit`
/// decisions per submission, waited for but not read back. Returns (decisions stepped,
/// median agent-steps per second, per-kernel seconds per decision if measurable).
pub fn measure_resident(
    env: &mut GpuVecEnv,
    seconds: f64,
    per_submit: u32,
) -> anyhow::Result<(u32, f64, Option<KernelSeconds>)> {
    let s = env.scenario().clone();
    let agent_steps = (env.factories() * s.lifters() * s.params.decision_period as usize * per_submit as usize) as f64;
    let actions = ResidentActions::random(env, 64);
    actions.step(env, 0, per_submit)?;
    let mut first = per_submit as u64;
    let (submissions, rate) = median_rate(seconds, agent_steps, || {
        actions.step(env, first, per_submit)?;
        first += per_submit as u64;
        Ok(())
    })?;
    let split = match kernel_split(env, &actions, 2) {
        Ok(split) => Some(split),
        Err(e) => {
            eprintln!("note: no per-kernel split: {e:#}");
            None
        }
    };
    Ok((submissions * per_submit, rate, split))
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if a.list_gpu_layouts {
        for c in LAYOUT_CHOICES {
            println!("{}\t{}={}\t{}\t{}", c.flag, c.option, c.value, c.watch, c.says);
        }
        return Ok(());
    }
    let (lifters, factories) = grid(&a)?;
    // Opened before the loop, so that a machine without an adapter gets one error.
    let adapter = match a.backend {
        Backend::Cpu => None,
        Backend::Gpu => Some(lifters::env::gpu_context()?.describe()),
    };
    let rows = measure_grid(&a, &lifters, &factories)?;
    anyhow::ensure!(!rows.is_empty(), "no configuration could be measured");
    let report = BenchReport {
        backend: format!("{:?}", a.backend).to_lowercase(),
        adapter,
        threads: rayon::current_num_threads(),
        resident: a.resident,
        layout: a.layout,
        rows,
    };
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&a, &report, &lifters, &factories);
    }
    Ok(())
}

/// The lifter and factory counts to measure, once the arguments are checked.
fn grid(a: &BenchArgs) -> anyhow::Result<(Vec<usize>, Vec<usize>)> {
    let default_factories = match a.backend {
        Backend::Cpu => vec![1, 64, 1024, 4096],
        Backend::Gpu => vec![1024, 4096, 16_384, 65_536],
    };
    let lifters = a.lifters.clone().unwrap_or_else(|| match a.backend {
        Backend::Cpu => vec![1, 4, 6, 64],
        Backend::Gpu => vec![6],
    });
    let factories = a.factories.clone().unwrap_or(default_factories);
    anyhow::ensure!(factories.iter().all(|&f| f >= 1), "--factories must be at least 1");
    let most = lifters::sim::consts::MAX_LIFTERS as usize;
    anyhow::ensure!(lifters.iter().all(|n| (1..=most).contains(n)), "--lifters must be 1..={most}");
    anyhow::ensure!(!a.resident || a.backend == Backend::Gpu, "--resident needs --backend gpu");
    if let Some(c) = a.layout.0.choices().next() {
        anyhow::ensure!(a.resident, "--{} needs --resident", c.flag);
    }
    Ok((lifters, factories))
}

/// A row for every lifter count and factory count that could be measured; on the GPU, a
/// size beyond its memory or limits is reported and the others still run.
fn measure_grid(a: &BenchArgs, lifters: &[usize], factories: &[usize]) -> anyhow::Result<Vec<BenchRow>> {
    let mut rows = vec![];
    let bar = (!a.json).then(|| lifters::env::progress_bar((lifters.len() * factories.len()) as u64, "benchmarking"));
    for &n in lifters {
        let name = scenario_for(n);
        let s = scenario::load(&name, 0)?;
        for &f in factories {
            match measure_row(a, &name, n, &s, f) {
                Ok(row) => rows.push(row),
                Err(e) if a.backend == Backend::Gpu => {
                    eprintln!("error: {name} × {f} factories: {}", format!("{e:#}").replace('\n', " "))
                }
                Err(e) => return Err(e),
            }
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(rows)
}

/// Scenario `s`, named `name` for its `n` lifters, measured at `f` factories as `a` asks.
fn measure_row(a: &BenchArgs, name: &str, n: usize, s: &Scenario, f: usize) -> anyhow::Result<BenchRow> {
    let ((decisions, rate, kernel_seconds), sizes): (_, Option<ArraySizes>) = if a.resident {
        let mut env = GpuVecEnv::with_context(lifters::env::gpu_context()?, s, f, GpuOptions::from(a.layout.0))?;
        let sizes = env.array_sizes();
        (measure_resident(&mut env, a.seconds, a.per_submit)?, Some(sizes))
    } else {
        let mut env = lifters::env::make_env(s, f, a.backend)?;
        let (decisions, rate) = measure(env.as_mut(), a.seconds)?;
        ((decisions, rate, None), None)
    };
    Ok(BenchRow {
        scenario: name.to_string(),
        lifters: n,
        factories: f,
        decisions,
        decision_period: s.params.decision_period,
        agent_steps_per_s: rate,
        decisions_per_s: rate / s.params.decision_period as f64,
        kernel_seconds,
        staged_obs_rows: sizes.map(|z| z.staged_obs_rows).filter(|&rows| rows > 0),
        subgroup_loads: sizes.map(|z| z.subgroup_loads),
        uniform_scene_arrays: sizes.map(|z| z.uniform_scene.count_ones()),
    })
}

/// The report as a table: the rate per lifter and factory count, then each row's split.
fn print_report(a: &BenchArgs, report: &BenchReport, lifters: &[usize], factories: &[usize]) {
    match &report.adapter {
        Some(gpu) => println!(
            "{} backend on {gpu}{}; median agent-steps/s",
            report.backend,
            if a.resident {
                let layout: String = a.layout.0.choices().map(|c| format!(", {}", c.says)).collect();
                format!(", device-resident, {} decisions per submission{layout}", a.per_submit)
            } else {
                String::new()
            }
        ),
        None => println!("{} backend, {} threads; median agent-steps/s", report.backend, report.threads),
    }
    print!("{:>10}", "lifters");
    for f in factories {
        print!("{:>14}", format!("{f} fact."));
    }
    println!();
    for &n in lifters {
        print!("{n:>10}");
        for &f in factories {
            match report.rows.iter().find(|r| r.lifters == n && r.factories == f) {
                Some(r) => print!("{:>14.0}", r.agent_steps_per_s),
                None => print!("{:>14}", "-"),
            }
        }
        println!();
    }
    for r in &report.rows {
        if let Some(split) = &r.kernel_seconds {
            print_split(r, split);
        }
    }
}

/// One row's per-kernel GPU time per decision, largest first, with its share.
fn print_split(r: &BenchRow, split: &[(String, f64)]) {
    let total: f64 = split.iter().map(|(_, t)| t).sum();
    let staged = r.staged_obs_rows.map(|rows| format!(", observations staged {rows} lifters a workgroup"));
    let loads = match r.subgroup_loads {
        Some(true) => ", loads shared by subgroups",
        Some(false) => ", loads in every lane",
        None => "",
    };
    let scene = r.uniform_scene_arrays.map_or(String::new(), |n| {
        format!(", {n} of {} scenario arrays in uniform buffers", lifters::sim::scenario::SceneArray::ALL.len())
    });
    println!(
        "\n{} × {} factories: GPU time per decision {:.3} ms{}{loads}{scene}",
        r.scenario,
        r.factories,
        total * 1e3,
        staged.unwrap_or_default()
    );
    let mut sorted = split.to_vec();
    sorted.sort_by(|a, b| b.1.total_cmp(&a.1));
    let width = sorted.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    for (k, t) in sorted {
        println!("  {k:<width$} {:>9.3} ms {:>6.1} %", t * 1e3, 100.0 * t / total.max(f64::MIN_POSITIVE));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use lifters::gpu::ObsStores;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        layout: Layout,
    }

    fn parse(args: &[&str]) -> Result<GpuLayout, clap::Error> {
        Flags::try_parse_from(std::iter::once("bench").chain(args.iter().copied())).map(|f| f.layout.0)
    }

    /// Each flag selects its choice of the table, flags of one option exclude each other,
    /// and the report names every flag, given or not, as it always has.
    #[test]
    fn the_layout_flags_are_the_table() {
        assert_eq!(parse(&[]).unwrap(), GpuLayout::default());
        for c in LAYOUT_CHOICES {
            assert_eq!(parse(&[&format!("--{}", c.flag)]).unwrap(), GpuLayout::with(c), "--{}", c.flag);
        }
        let e = parse(&["--skip-obs-stores", "--stage-obs-stores"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::ArgumentConflict, "{e}");
        let layout = parse(&["--unfused", "--scene-storage", "--stage-obs-stores"]).unwrap();
        let want =
            GpuLayout { unfused: true, obs_stores: ObsStores::Staged, scene_in_storage: true, ..Default::default() };
        assert_eq!(layout, want);
        assert_eq!(
            serde_json::to_string(&Layout(layout)).unwrap(),
            r#"{"constant_counts":false,"ray_threads":false,"unfused":true,"skip_obs_stores":false,"stage_obs_stores":true,"plain_loads":false,"scene_storage":true}"#
        );
    }
}
