//! `lifters experiment`: the paper's whole evaluation from one spec (`spec.rs`) — train
//! every cell of a matrix, evaluate it and the reference policies, measure fault tolerance
//! and scaling, then draw the figures and write the report (`docs/experiments.md`).
//!
//! ```text
//! DIR/spec.json                       the spec as run (a resume must match it)
//! DIR/demos/<scenario>.demo           demonstrations, for configs with GAIL or BC
//! DIR/configs/<trainer>-<scenario>.yaml   the config each cell trains (budget, demos)
//! DIR/runs/<scenario>-<trainer>-s<seed>/  each cell's run directory (`lifters train`'s)
//! DIR/results/cells/<cell>.json       a finished cell: its evaluation and timings
//! DIR/results/references/<scenario>-<policy>.json   the demonstrator and random
//! DIR/results/faults.json, scaling.json
//! DIR/*.png, DIR/faults.gif, DIR/report.md   drawn from the files above only
//! ```
//!
//! A result file is written (atomically) only when its work is complete, and the report
//! is deleted when a run starts and rewritten from the result files when it ends, so a
//! killed or failed run never leaves a report that claims unfinished work. `--resume`
//! keeps every result that reads back whole and continues the rest: a cell with a
//! checkpoint resumes from it (with fresh episodes, as `train --resume` does, so its
//! numbers are not bit-equal to an uninterrupted run's); a cell killed before its first
//! checkpoint, or whose files are damaged, is rerun from the start, and says so.

pub mod faults;
pub mod figures;
pub mod report;
pub mod scaling;
pub mod spec;

use crate::env::Backend;
use crate::learn::data::binfile::write_atomic;
use crate::learn::data::demos::Demos;
use crate::learn::infer::eval::{ActorChoice, EvalReport, evaluate};
use crate::learn::infer::policy::Mode;
use crate::learn::nn::device::device;
use crate::learn::train::config::{Count, TrainerConfig};
use crate::learn::train::{TrainOptions, check_resume, checkpoints, load_run_policy, read_metrics, train};
use crate::sim::scenario::{self, Scenario};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use spec::{PolicyRef, Spec, Trainer, cell_name};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    pub spec: PathBuf,
    /// `experiments/<name>` when not given.
    pub out: Option<PathBuf>,
    pub resume: bool,
    /// Cells trained at once.
    pub jobs: usize,
    pub backend: Backend,
    pub show_progress: bool,
}

/// What a finished experiment reports.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub dir: PathBuf,
    pub report: PathBuf,
    /// Pieces of work done by this process, and kept from an earlier one.
    pub done: usize,
    pub kept: usize,
    pub seconds: f64,
}

/// A finished cell of the matrix: `lifters eval`'s report of its policy, and its timings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    pub scenario: String,
    pub trainer: String,
    /// `ppo` or `sac`.
    pub algorithm: String,
    pub seed: u32,
    pub decisions: u64,
    /// Wall seconds of training over every process that worked on the run.
    pub train_seconds: f64,
    pub eval_seconds: f64,
    pub eval: EvalReport,
    /// The git revision of the binary that evaluated the cell.
    #[serde(default = "unknown_revision")]
    pub revision: String,
}

/// What results written before cells recorded their revision say.
fn unknown_revision() -> String {
    "unrecorded".into()
}

/// A scripted policy's evaluation on one scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceResult {
    pub scenario: String,
    pub policy: String,
    pub eval_seconds: f64,
    pub eval: EvalReport,
}

/// One cell of the matrix.
#[derive(Clone, Debug)]
pub struct Cell {
    pub scenario: String,
    pub trainer: Trainer,
    pub seed: u32,
}

impl Cell {
    pub fn id(&self) -> String {
        cell_id(&self.scenario, &self.trainer.name, self.seed)
    }
}

pub fn cell_id(scenario: &str, trainer: &str, seed: u32) -> String {
    format!("{}-{trainer}-s{seed}", cell_name(scenario))
}

/// The experiment's folder and the paths in it.
pub struct Layout {
    pub dir: PathBuf,
}

impl Layout {
    pub fn runs(&self) -> PathBuf {
        self.dir.join("runs")
    }
    pub fn run(&self, cell: &str) -> PathBuf {
        self.runs().join(cell)
    }
    pub fn demo(&self, scenario: &str) -> PathBuf {
        self.dir.join("demos").join(format!("{}.demo", cell_name(scenario)))
    }
    pub fn cell_config(&self, trainer: &str, scenario: &str) -> PathBuf {
        self.dir.join("configs").join(format!("{trainer}-{}.yaml", cell_name(scenario)))
    }
    pub fn cell_result(&self, cell: &str) -> PathBuf {
        self.dir.join("results").join("cells").join(format!("{cell}.json"))
    }
    pub fn reference(&self, scenario: &str, policy: &str) -> PathBuf {
        self.dir.join("results").join("references").join(format!("{}-{policy}.json", cell_name(scenario)))
    }
    pub fn faults(&self) -> PathBuf {
        self.dir.join("results").join("faults.json")
    }
    pub fn scaling(&self) -> PathBuf {
        self.dir.join("results").join("scaling.json")
    }
    pub fn report(&self) -> PathBuf {
        self.dir.join("report.md")
    }
}

/// Reads a result file; `None` when it is missing or does not read back whole.
pub fn read_result<T: for<'de> Deserialize<'de>>(path: &Path) -> Option<T> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

pub fn write_result<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
    }
    write_atomic(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// What every piece of work reads: the spec, the folder, the progress display.
pub struct Experiment<'a> {
    pub spec: &'a Spec,
    pub layout: Layout,
    pub backend: Backend,
    pub bars: indicatif::MultiProgress,
    pub show_progress: bool,
    /// Notes for the report (cells rerun, damaged files), in the order they happened.
    pub notices: Mutex<Vec<String>>,
    /// The training bars of the cells in progress, and the decisions of the cells done:
    /// what the overall bar (in decisions, so its estimate of the time left weighs
    /// cells by their budget) shows.
    training: Mutex<Vec<(String, indicatif::ProgressBar)>>,
    decisions_done: std::sync::atomic::AtomicU64,
}

impl Experiment<'_> {
    /// Prints a notice above the bars and keeps it for the report.
    pub fn notice(&self, text: String) {
        if self.show_progress {
            let _ = self.bars.println(&text);
        } else {
            eprintln!("{text}");
        }
        self.notices.lock().unwrap_or_else(|p| p.into_inner()).push(text);
    }

    /// A bar for one piece of work, under the overall one.
    pub fn bar(&self, len: u64, what: &str) -> indicatif::ProgressBar {
        let b = crate::env::progress_bar(len, what);
        b.set_prefix(what.to_string());
        if self.show_progress { self.bars.add(b) } else { indicatif::ProgressBar::hidden() }
    }

    /// Evaluates `actor` on `s` with the spec's eval protocol.
    pub fn evaluate(&self, s: &Scenario, actor: ActorChoice, label: &str) -> anyhow::Result<EvalReport> {
        let bar = self.bar(self.spec.eval.seeds as u64, &format!("evaluating {label} on {}", s.config.name));
        let r = evaluate(s, actor, label, self.spec.eval.seeds, 0, self.spec.eval.steps, self.backend, || bar.inc(1));
        bar.finish_and_clear();
        r
    }
}

/// Runs (or, with `resume`, continues) the experiment of `o.spec`.
pub fn run(o: &ExperimentOptions) -> anyhow::Result<Outcome> {
    let started = Instant::now();
    let spec = Spec::load(&o.spec)?;
    anyhow::ensure!(o.jobs >= 1, "jobs must be at least 1");
    let dir = o.out.clone().unwrap_or_else(|| PathBuf::from("experiments").join(&spec.name));
    let layout = Layout { dir };
    claim_folder(&layout, &spec, o.resume)?;
    // The report describes finished work only; it is written again at the end.
    let _ = std::fs::remove_file(layout.report());
    let ctx = Experiment {
        spec: &spec,
        layout,
        backend: o.backend,
        bars: indicatif::MultiProgress::new(),
        show_progress: o.show_progress,
        notices: Mutex::new(vec![]),
        training: Mutex::new(vec![]),
        decisions_done: 0.into(),
    };
    let work = plan(&ctx)?;
    let total = work.len() + usize::from(spec.faults.is_some()) + usize::from(spec.scaling.is_some());
    let budget: u64 = work.iter().map(|w| w.decisions(&ctx)).sum();
    let overall = overall_bar(&ctx, budget);
    let pieces = AtomicUsize::new(0);
    let show = || {
        let active: u64 =
            ctx.training.lock().unwrap_or_else(|p| p.into_inner()).iter().map(|(_, b)| b.position()).sum();
        overall.set_position(ctx.decisions_done.load(Relaxed) + active);
        overall.set_message(format!("{}/{total} pieces of work", pieces.load(Relaxed)));
    };
    let mut tally = Tally::default();
    // Demonstrations first: the cells that need them would otherwise wait on each other.
    let (first, rest): (Vec<_>, Vec<_>) = work.into_iter().partition(|w| matches!(w, Work::Demos { .. }));
    for batch in [first, rest] {
        for (what, cell, r) in run_batch(&ctx, batch, o, &show, &pieces) {
            tally.record(&ctx, what, cell, r);
        }
    }
    // Faults and scaling may use the matrix's policies, so they follow it, and are
    // measured again when one of those policies was (re)trained.
    if tally.retrained {
        let _ = std::fs::remove_file(ctx.layout.faults());
        let _ = std::fs::remove_file(ctx.layout.scaling());
    }
    for (what, r) in [("the fault measurement", faults::run(&ctx)), ("the scaling measurement", scaling::run(&ctx))] {
        if let Some(r) = r.transpose() {
            tally.record(&ctx, what.to_string(), false, r);
        }
    }
    overall.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let notices = ctx.notices.into_inner().unwrap_or_else(|p| p.into_inner());
    let report = report::write(&spec, &ctx.layout, &report::RunFacts { backend: o.backend, seconds, notices })?;
    anyhow::ensure!(
        tally.failures.is_empty(),
        "{} of {total} pieces of work failed ({}); the report at {} lists only what finished; fix the cause and resume the experiment",
        tally.failures.len(),
        tally.failures.join(", "),
        report.display()
    );
    Ok(Outcome { dir: ctx.layout.dir.clone(), report, done: tally.done, kept: tally.kept, seconds })
}

/// The experiment's one progress line: training decisions done of the whole budget.
fn overall_bar(ctx: &Experiment, budget: u64) -> indicatif::ProgressBar {
    let overall = ctx.bar(budget.max(1), "experiment");
    overall.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {msg} · {pos}/{len} training decisions · {elapsed} · eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    overall
}

/// What one piece of work came to: its description, whether it is a matrix cell, and
/// whether it did its work (`false`: it found it done).
type PieceOutcome = (String, bool, anyhow::Result<bool>);

/// Runs `batch` on `o.jobs` workers, calling `show` while they work (when progress is
/// shown) and once after.
fn run_batch(
    ctx: &Experiment,
    batch: Vec<Work>,
    o: &ExperimentOptions,
    show: &(dyn Fn() + Sync),
    pieces: &AtomicUsize,
) -> Vec<PieceOutcome> {
    let queue = Mutex::new(batch.into_iter());
    // The display's ticker runs until the batch's workers are done.
    let running = AtomicBool::new(true);
    let outcomes = Mutex::new(vec![]);
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..o.jobs)
            .map(|_| {
                scope.spawn(|| {
                    loop {
                        let Some(w) = queue.lock().unwrap_or_else(|p| p.into_inner()).next() else { break };
                        let r = w.run(ctx);
                        ctx.decisions_done.fetch_add(w.decisions(ctx), Relaxed);
                        pieces.fetch_add(1, Relaxed);
                        let cell = matches!(w, Work::Cell(_));
                        outcomes.lock().unwrap_or_else(|p| p.into_inner()).push((w.describe(), cell, r));
                    }
                })
            })
            .collect();
        if o.show_progress {
            scope.spawn(|| {
                while running.load(Relaxed) {
                    show();
                    std::thread::sleep(std::time::Duration::from_millis(250));
                }
            });
        }
        for w in workers {
            let _ = w.join();
        }
        running.store(false, Relaxed);
        show();
    });
    outcomes.into_inner().unwrap_or_else(|p| p.into_inner())
}

/// The pieces of work done, kept and failed so far.
#[derive(Default)]
struct Tally {
    done: usize,
    kept: usize,
    /// A matrix cell was trained in this run, so the measurements using its policy are stale.
    retrained: bool,
    failures: Vec<String>,
}

impl Tally {
    fn record(&mut self, ctx: &Experiment, what: String, cell: bool, r: anyhow::Result<bool>) {
        match r {
            Ok(true) => {
                self.done += 1;
                self.retrained |= cell;
            }
            Ok(false) => self.kept += 1,
            Err(e) => {
                ctx.notice(format!("{what} failed: {e:#}"));
                self.failures.push(what);
            }
        }
    }
}

/// A new experiment gets an empty folder; a resumed one the folder of the same spec.
fn claim_folder(layout: &Layout, spec: &Spec, resume: bool) -> anyhow::Result<()> {
    let saved = layout.dir.join("spec.json");
    // The trainer configs' contents too: an edited config is a different experiment.
    let configs: std::collections::BTreeMap<String, String> =
        spec.trainers()?.into_iter().map(|t| Ok((t.name, t.config.to_yaml()?))).collect::<anyhow::Result<_>>()?;
    let this = serde_json::to_string_pretty(&serde_json::json!({ "spec": spec, "trainer_configs": configs }))?;
    if resume {
        let text = std::fs::read_to_string(&saved)
            .with_context(|| format!("cannot resume: no experiment at {} (no spec.json)", layout.dir.display()))?;
        anyhow::ensure!(
            text == this,
            "cannot resume: the spec or a trainer config differs from the one {} was started with ({}); resume with the same ones or choose another output folder",
            layout.dir.display(),
            saved.display()
        );
        return Ok(());
    }
    anyhow::ensure!(
        !saved.exists(),
        "{} already holds an experiment; resume it or choose another output folder",
        layout.dir.display()
    );
    // Cells delete run directories they find incomplete: never in a folder of other files.
    let occupied = std::fs::read_dir(&layout.dir).map(|mut d| d.next().is_some()).unwrap_or(false);
    anyhow::ensure!(
        !occupied,
        "{} is not empty and holds no experiment; choose another output folder",
        layout.dir.display()
    );
    std::fs::create_dir_all(&layout.dir).with_context(|| format!("cannot create {}", layout.dir.display()))?;
    write_atomic(&saved, this.as_bytes())
}

/// A piece of the matrix's work.
enum Work {
    Demos { scenario: String, episodes: usize },
    Cell(Box<Cell>),
    Reference { scenario: String, policy: PolicyRef },
}

fn plan(ctx: &Experiment) -> anyhow::Result<Vec<Work>> {
    let Some(m) = &ctx.spec.matrix else { return Ok(vec![]) };
    let trainers = ctx.spec.trainers()?;
    let mut work = vec![];
    for scenario in &m.scenarios {
        if trainers.iter().any(|t| needs_demos(&t.config)) {
            work.push(Work::Demos { scenario: scenario.clone(), episodes: m.demo_episodes });
        }
        for policy in [PolicyRef::Demonstrator, PolicyRef::Random] {
            work.push(Work::Reference { scenario: scenario.clone(), policy });
        }
        for trainer in &trainers {
            write_cell_config(ctx, trainer, scenario)?;
            for &seed in &m.seeds {
                work.push(Work::Cell(Box::new(Cell { scenario: scenario.clone(), trainer: trainer.clone(), seed })));
            }
        }
    }
    Ok(work)
}

/// The config a cell trains: the trainer's, with the spec's budget and this experiment's
/// demonstrations of the cell's scenario.
fn write_cell_config(ctx: &Experiment, trainer: &Trainer, scenario: &str) -> anyhow::Result<()> {
    let m = ctx.spec.matrix.as_ref().expect("cells come from the matrix");
    let budget = Budget {
        max_steps: m.max_steps,
        summary_freq: m.summary_freq,
        checkpoint_interval: m.checkpoint_interval,
        mask_unsafe_moves: m.mask_unsafe_moves,
    };
    write_config(&trainer.config, &ctx.layout.cell_config(&trainer.name, scenario), &ctx.layout.demo(scenario), budget)
}

/// The step counts a spec may replace in a trainer config.
#[derive(Clone, Copy)]
pub struct Budget {
    pub max_steps: Count,
    pub summary_freq: Option<Count>,
    pub checkpoint_interval: Option<Count>,
    /// Replaces every config's `network_settings.mask_unsafe_moves`.
    pub mask_unsafe_moves: Option<bool>,
}

/// Writes `config` with `budget` and the demonstrations at `demo` to `path` (rewritten
/// only when it changes, so a resumed run finds the config it started with).
pub fn write_config(config: &TrainerConfig, path: &Path, demo: &Path, budget: Budget) -> anyhow::Result<()> {
    let mut file = config.file.clone();
    file.max_steps = budget.max_steps;
    if let Some(f) = budget.summary_freq {
        file.summary_freq = f;
    }
    if let Some(c) = budget.checkpoint_interval {
        file.checkpoint_interval = c;
    }
    if let Some(m) = budget.mask_unsafe_moves {
        file.network_settings.mask_unsafe_moves = m;
    }
    // Absolute, because a trainer reads demo paths from the working directory.
    let demo = std::path::absolute(demo)?.display().to_string();
    if let Some(g) = file.reward_signals.gail.as_mut() {
        g.demo_path = demo.clone();
    }
    if let Some(b) = file.behavioral_cloning.as_mut() {
        b.demo_path = demo;
    }
    let yaml = file.resolve(&config.behavior)?.to_yaml()?;
    std::fs::create_dir_all(path.parent().expect("a file in a folder"))?;
    if std::fs::read_to_string(path).ok().as_deref() != Some(yaml.as_str()) {
        write_atomic(path, yaml.as_bytes())?;
    }
    Ok(())
}

/// Whether a trainer config reads demonstrations.
pub fn needs_demos(c: &TrainerConfig) -> bool {
    c.gail.is_some() || c.bc.is_some()
}

impl Work {
    /// The training decisions it stands for (what the overall bar counts).
    fn decisions(&self, ctx: &Experiment) -> u64 {
        match (self, &ctx.spec.matrix) {
            (Work::Cell(_), Some(m)) => m.max_steps.0,
            _ => 0,
        }
    }

    fn describe(&self) -> String {
        match self {
            Work::Demos { scenario, .. } => format!("demonstrations of {scenario}"),
            Work::Cell(c) => format!("cell {}", c.id()),
            Work::Reference { scenario, policy } => format!("{} on {scenario}", policy.label()),
        }
    }

    /// Does the work unless its result is already there; true when it did.
    fn run(&self, ctx: &Experiment) -> anyhow::Result<bool> {
        match self {
            Work::Demos { scenario, episodes } => record_demos(ctx, scenario, *episodes, &ctx.layout.demo(scenario)),
            Work::Cell(c) => run_cell(ctx, c),
            Work::Reference { scenario, policy } => {
                let path = ctx.layout.reference(scenario, &policy.label());
                if read_result::<ReferenceResult>(&path).is_some() {
                    return Ok(false);
                }
                let s = scenario::load(scenario, 0)?;
                let started = Instant::now();
                let actor = match policy {
                    PolicyRef::Random => crate::env::ScriptedPolicy::Random,
                    _ => crate::env::ScriptedPolicy::Demonstrator,
                };
                let eval = ctx.evaluate(&s, ActorChoice::Scripted(actor), &policy.label())?;
                let r = ReferenceResult {
                    scenario: scenario.clone(),
                    policy: policy.label(),
                    eval_seconds: started.elapsed().as_secs_f64(),
                    eval,
                };
                write_result(&path, &r)?;
                Ok(true)
            }
        }
    }
}

/// Records `episodes` demonstrator episodes of `scenario` to `path` unless it holds them.
pub fn record_demos(ctx: &Experiment, scenario: &str, episodes: usize, path: &Path) -> anyhow::Result<bool> {
    let s = scenario::load(scenario, 0)?;
    if let Ok(d) = Demos::load(path) {
        if d.check_matches(&s, "").is_ok() && d.episodes == episodes {
            return Ok(false);
        }
        ctx.notice(format!("{}: not the demonstrations this spec asks for; recording them again", path.display()));
    }
    std::fs::create_dir_all(path.parent().expect("in demos/"))?;
    let decisions = (s.params.max_steps / s.params.decision_period) as u64;
    let bar = ctx.bar(episodes.div_ceil(16) as u64 * decisions, &format!("recording demonstrations of {scenario}"));
    let d = Demos::record(&s, episodes, 0.0, |t| bar.set_position(t))?;
    bar.finish_and_clear();
    d.save(path)?;
    Ok(true)
}

/// Trains (or finishes training) a cell and evaluates its policy.
fn run_cell(ctx: &Experiment, cell: &Cell) -> anyhow::Result<bool> {
    let id = cell.id();
    let m = ctx.spec.matrix.as_ref().expect("cells come from the matrix");
    let result_path = ctx.layout.cell_result(&id);
    let run_dir = ctx.layout.run(&id);
    if let Some(r) = read_result::<CellResult>(&result_path) {
        if run_dir.join("policy.bin").exists() && read_metrics(&run_dir).is_ok() && r.decisions >= m.max_steps.0 {
            return Ok(false);
        }
        ctx.notice(format!("cell {id}: its run directory is damaged or incomplete; rerunning the cell"));
        let _ = std::fs::remove_file(&result_path);
        remove_run(&run_dir)?;
    }
    let nn = device(ctx.backend)?;
    let policy = match train_cell(ctx, cell).and_then(|_| load_run_policy(&run_dir, &nn)) {
        Ok((p, _)) => p,
        Err(e) if run_dir.join("policy.bin").exists() => {
            ctx.notice(format!("cell {id}: its policy does not load ({e:#}); rerunning the cell"));
            remove_run(&run_dir)?;
            train_cell(ctx, cell)?;
            load_run_policy(&run_dir, &nn)?.0
        }
        Err(e) => return Err(e),
    };
    let rows = read_metrics(&run_dir)?;
    let last = rows.last().with_context(|| format!("cell {id}: the run wrote no metrics row"))?;
    let s = scenario::load(&cell.scenario, 0)?;
    policy.check_fits(&s)?;
    let started = Instant::now();
    let eval = ctx.evaluate(&s, ActorChoice::Trained(&policy, Mode::Sample), &id)?;
    let r = CellResult {
        scenario: cell.scenario.clone(),
        trainer: cell.trainer.name.clone(),
        algorithm: format!("{:?}", cell.trainer.config.file.trainer_type).to_lowercase(),
        seed: cell.seed,
        decisions: last.step,
        train_seconds: last.wall_seconds,
        eval_seconds: started.elapsed().as_secs_f64(),
        eval,
        revision: report::REVISION.to_string(),
    };
    write_result(&result_path, &r)?;
    Ok(true)
}

fn remove_run(run_dir: &Path) -> anyhow::Result<()> {
    match std::fs::remove_dir_all(run_dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cannot remove {}", run_dir.display()))
        }
        _ => Ok(()),
    }
}

/// Leaves the cell's run directory with its `policy.bin`: trained from scratch, resumed
/// from its newest checkpoint, or kept when it is already there.
fn train_cell(ctx: &Experiment, cell: &Cell) -> anyhow::Result<()> {
    let id = cell.id();
    let run_dir = ctx.layout.run(&id);
    if run_dir.join("policy.bin").exists() {
        return Ok(());
    }
    let m = ctx.spec.matrix.as_ref().expect("cells come from the matrix");
    let mut o = TrainOptions::new(ctx.layout.cell_config(&cell.trainer.name, &cell.scenario), &cell.scenario, &id);
    o.runs_dir = ctx.layout.runs();
    o.backend = ctx.backend;
    o.factories = m.factories;
    o.seed = cell.seed;
    let bar = ctx.bar(m.max_steps.0, &format!("training {id}"));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} decisions {per_sec} eta {eta} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    o.progress = Some(bar.clone());
    ctx.training.lock().unwrap_or_else(|p| p.into_inner()).push((id.clone(), bar.clone()));
    let r = train_or_resume(ctx, &o, &id, &run_dir);
    ctx.training.lock().unwrap_or_else(|p| p.into_inner()).retain(|(cell, _)| *cell != id);
    bar.finish_and_clear();
    r
}

/// Trains the cell, resuming it from its checkpoint when it has one.
fn train_or_resume(ctx: &Experiment, o: &TrainOptions, id: &str, run_dir: &Path) -> anyhow::Result<()> {
    let mut o = o.clone();
    if run_dir.exists() {
        let has_checkpoint = checkpoints(run_dir).map(|c| !c.is_empty()).unwrap_or(false);
        if !has_checkpoint {
            ctx.notice(format!("cell {id}: interrupted before its first checkpoint; rerunning it from the start"));
        } else if let Err(e) = check_resume(&o) {
            ctx.notice(format!("cell {id}: cannot resume ({e:#}); rerunning it from the start"));
        } else {
            // From here on an error is the training's own (a NaN, a full disk): it fails
            // the cell and keeps its checkpoints for the next --resume.
            o.resume = true;
            train(&o)?;
            ctx.notice(format!("cell {id}: resumed from its checkpoint"));
            return Ok(());
        }
        remove_run(run_dir)?;
    }
    train(&o).map(|_| ())
}
