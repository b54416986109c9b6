//! `lifters train`: the training loop around PPO (with GAIL and BC) or SAC, and the run
//! directory it leaves behind (`docs/learning.md`):
//!
//! ```text
//! runs/R/config.yaml        the resolved trainer config (every key filled in)
//! runs/R/run.json           scenario, seed, factories, backend
//! runs/R/metrics.csv        one row every summary_freq agent steps
//! runs/R/events.out.tfevents.*  the same rows for TensorBoard, one file per process
//! runs/R/checkpoints/*.ckpt every checkpoint_interval agent steps, written atomically
//! runs/R/policy.bin         the final policy
//! ```
//!
//! `--resume` reloads the newest checkpoint (networks, optimizer moments, normaliser,
//! random states, step count), drops metrics rows written after it and continues. The
//! factories restart from fresh episodes: their state is not part of a checkpoint.
//!
//! The checkpoint format is in `checkpoint.rs`, the run directory's other files in
//! `run_dir.rs`, the trainer config in `config.rs`, the metrics rows and what shows them
//! in `metrics.rs`, `tensorboard.rs` and `curves.rs`, and the small scenario of the
//! learning tests in `testbed.rs`; this file holds the loop.

mod checkpoint;
pub mod config;
pub mod curves;
pub mod metrics;
mod run_dir;
pub mod tensorboard;
pub mod testbed;

pub use checkpoint::checkpoints;
pub use metrics::{METRICS_HEADER, MetricsRow, read_metrics};
pub use run_dir::{RunInfo, load_run_policy, read_run_info};

use crate::env::Backend;
use crate::gpu::GpuVecEnv;
use crate::learn::algo::bc::Bc;
use crate::learn::algo::curiosity::Curiosity;
use crate::learn::algo::dagger::Labeller;
use crate::learn::algo::gail::Gail;
use crate::learn::algo::ppo::{Ppo, PpoHyper, Signal};
use crate::learn::algo::sac::Sac;
use crate::learn::algo::shaping::Shaping;
use crate::learn::data::demos::Demos;
use crate::learn::infer::policy::Policy;
use crate::learn::nn::device::device;
use crate::learn::nn::model::NetworkConfig;
use crate::learn::rollout::{Collector, EpisodeStats};
use crate::sim::scenario::{self, Scenario};
use crate::sim::vecenv::VecEnv;
use anyhow::Context;
use checkpoint::{TrainState, restore, save_checkpoint};
use config::{Algorithm, ShapingSettings, TrainerConfig};
use run_dir::{append_metrics, check_resumable, create_run_dir, open_metrics, truncate_metrics};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct TrainOptions {
    pub config: PathBuf,
    pub scenario: String,
    pub run_id: String,
    pub runs_dir: PathBuf,
    pub backend: Backend,
    pub factories: usize,
    pub seed: u32,
    pub resume: bool,
    /// Overrides the config's `max_steps` (measurements, smoke runs).
    pub max_steps: Option<u64>,
    pub show_progress: bool,
    /// A bar to drive instead of the run's own (`lifters experiment` shows one per cell);
    /// it is left to its owner to finish.
    pub progress: Option<indicatif::ProgressBar>,
    /// Stop after this many updates, as if interrupted (tests of `--resume`).
    pub stop_after_updates: Option<u64>,
    /// Make the policy loss NaN at this update (tests of the NaN guard).
    pub poison_update: Option<u64>,
}

impl TrainOptions {
    pub fn new(config: impl Into<PathBuf>, scenario: &str, run_id: &str) -> Self {
        TrainOptions {
            config: config.into(),
            scenario: scenario.to_string(),
            run_id: run_id.to_string(),
            runs_dir: PathBuf::from("runs"),
            backend: Backend::Cpu,
            factories: 16,
            seed: 0,
            resume: false,
            max_steps: None,
            show_progress: false,
            progress: None,
            stop_after_updates: None,
            poison_update: None,
        }
    }
    pub fn run_dir(&self) -> PathBuf {
        self.runs_dir.join(&self.run_id)
    }
}

#[derive(Clone, Debug)]
pub struct TrainReport {
    pub run_dir: PathBuf,
    /// Agent decisions trained on (what the config's `max_steps` counts, as in ML-Agents).
    pub steps: u64,
    pub updates: u64,
    pub seconds: f64,
    /// Agent decisions per second of this process's training (simulation + learning).
    pub decisions_per_s: f64,
    /// Simulated agent-steps per second: `decisions_per_s × decision_period`.
    pub agent_steps_per_s: f64,
    /// Seconds of this process spent in each part of the updates (rollout, GAIL, PPO
    /// update, BC, …), in the order of the loop.
    pub phases: Vec<(String, f64)>,
    pub last_row: Option<MetricsRow>,
    /// True when `stop_after_updates` ended the run early.
    pub interrupted: bool,
    /// `--backend gpu`: what the networks' device held.
    pub device_memory: Option<DeviceMemory>,
}

/// What the networks' device held in a run, against what was planned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceMemory {
    /// burn's allocator's pages after the run ([`crate::learn::nn::device::reserved_memory`]):
    /// its pools keep them, so about its peak.
    pub reserved: u64,
    /// PPO's plan for a rollout and one pass of its update ([`Ppo::planned_update_bytes`]).
    pub planned: Option<u64>,
    /// The device's memory, where the driver tells it.
    pub memory: Option<u64>,
}

/// Means of the losses since the last row.
#[derive(Default)]
struct Window {
    sums: [f64; 6],
    counts: [u32; 6],
    learning_rate: f64,
}

const POLICY: usize = 0;
const VALUE: usize = 1;
const ENTROPY: usize = 2;
const GAIL: usize = 3;
const GAIL_GP: usize = 4;
const BC: usize = 5;

impl Window {
    fn add(&mut self, k: usize, v: f32) {
        if !v.is_nan() {
            self.sums[k] += v as f64;
            self.counts[k] += 1;
        }
    }
    fn mean(&self, k: usize) -> f64 {
        if self.counts[k] == 0 { f64::NAN } else { self.sums[k] / self.counts[k] as f64 }
    }
}

/// The trainer of either kind.
#[allow(clippy::large_enum_variant)] // one per process: its size does not matter
enum Learner {
    Ppo { ppo: Box<Ppo>, gail: Option<Gail>, bc: Option<Bc>, curiosity: Option<Curiosity>, shaping: Option<Shaping> },
    Sac(Box<Sac>),
}

impl Learner {
    fn policy(&self) -> Policy {
        match self {
            Learner::Ppo { ppo, .. } => ppo.policy(),
            Learner::Sac(s) => s.policy(),
        }
    }
}

fn load_demos(path: &str, s: &Scenario) -> anyhow::Result<Arc<Demos>> {
    let d = Demos::load(Path::new(path))?;
    d.check_matches(s, &format!("demo file {path}"))?;
    Ok(Arc::new(d))
}

fn build(cfg: &TrainerConfig, s: &Scenario, nn_device: &burn::prelude::Device, seed: u64) -> anyhow::Result<Learner> {
    let signals = reward_signals(cfg);
    let network = network(cfg, s, signals.len(), seed)?;
    let shaping = cfg.shaping.as_ref().map(|sh| shaping_signal(sh, cfg.extrinsic.gamma));
    match &cfg.algorithm {
        Algorithm::Ppo(h) => {
            let mut ppo = Ppo::new(h.clone(), signals, network, nn_device, seed)?;
            ppo.time_horizon = cfg.time_horizon;
            ppo.sequence_length = if cfg.memory_size > 0 { cfg.sequence_length } else { 1 };
            ppo.extrinsic_strength = cfg.extrinsic.strength as f32;
            let gail = gail(cfg, s, seed, nn_device)?;
            let bc = behavioural_cloning(cfg, h, s, ppo.sequence_length, seed)?;
            let curiosity = cfg.curiosity.as_ref().map(|c| {
                let (obs, actions) = (s.obs_len(), s.action_dim());
                Curiosity::new(obs, actions, c.strength, c.learning_rate, c.encoding_size.0 as usize, seed, nn_device)
            });
            Ok(Learner::Ppo { ppo: Box::new(ppo), gail, bc, curiosity, shaping })
        }
        Algorithm::Sac(h) => {
            anyhow::ensure!(cfg.gail.is_none(), "trainer config: reward_signals.gail is implemented for PPO only");
            anyhow::ensure!(
                cfg.curiosity.is_none(),
                "trainer config: reward_signals.curiosity is implemented for PPO only"
            );
            // One Q stream per signal: extrinsic and shaping, the only ones SAC takes.
            let gammas = signals.iter().map(|sig| sig.gamma).collect();
            let mut sac = Sac::new(h.clone(), network, gammas, shaping, nn_device, seed)?;
            sac.reward_strength = cfg.extrinsic.strength as f32;
            Ok(Learner::Sac(Box::new(sac)))
        }
    }
}

/// One value head per signal, in this order: extrinsic, GAIL, curiosity, shaping.
fn reward_signals(cfg: &TrainerConfig) -> Vec<Signal> {
    let mut signals = vec![Signal { name: "extrinsic", gamma: cfg.extrinsic.gamma }];
    if let Some(g) = &cfg.gail {
        signals.push(Signal { name: "gail", gamma: g.gamma });
    }
    if let Some(c) = &cfg.curiosity {
        signals.push(Signal { name: "curiosity", gamma: c.gamma });
    }
    if let Some(sh) = &cfg.shaping {
        signals.push(Signal { name: "shaping", gamma: sh.gamma.expect("resolved") });
    }
    signals
}

/// The network of `cfg` on scenario `s`, with `value_heads` value heads.
fn network(cfg: &TrainerConfig, s: &Scenario, value_heads: usize, seed: u64) -> anyhow::Result<NetworkConfig> {
    let network = NetworkConfig {
        obs_len: s.obs_len(),
        action_dim: s.action_dim(),
        continuous: s.params.continuous != 0,
        hidden_units: cfg.hidden_units,
        num_layers: cfg.num_layers,
        value_heads,
        normalize: cfg.normalize,
        memory_size: cfg.memory_size,
        mask_unsafe_moves: cfg.mask_unsafe_moves,
        seed,
    };
    anyhow::ensure!(
        !(network.mask_unsafe_moves && network.continuous),
        "network_settings.mask_unsafe_moves: scenario `{}` has continuous actions; masks are for discrete moves",
        s.config.name
    );
    Ok(network)
}

/// GAIL's discriminator on its demo file, when `reward_signals.gail` is configured.
fn gail(
    cfg: &TrainerConfig,
    s: &Scenario,
    seed: u64,
    nn_device: &burn::prelude::Device,
) -> anyhow::Result<Option<Gail>> {
    let Some(g) = &cfg.gail else { return Ok(None) };
    Ok(Some(Gail::new(
        load_demos(&g.demo_path, s)?,
        g.strength,
        g.use_actions,
        g.learning_rate,
        g.encoding_size.0 as usize,
        seed,
        nn_device,
    )))
}

/// Behavioural cloning from its demo file, when `behavioral_cloning` is configured; its
/// batch size and epochs default to PPO's (`h`).
fn behavioural_cloning(
    cfg: &TrainerConfig,
    h: &PpoHyper,
    s: &Scenario,
    sequence_length: usize,
    seed: u64,
) -> anyhow::Result<Option<Bc>> {
    let Some(b) = &cfg.bc else { return Ok(None) };
    let demos = load_demos(&b.demo_path, s)?;
    let mut bc = Bc::new(
        &demos,
        h.learning_rate,
        b.strength,
        b.steps.0,
        b.batch_size.map(|x| x.0 as usize).unwrap_or(h.batch_size),
        b.num_epoch.map(|x| x.0 as usize).unwrap_or(h.num_epoch),
        b.samples_per_update.0 as usize,
        sequence_length,
        seed,
    );
    bc.max_labelled = b.dagger_samples.0 as usize;
    Ok(Some(bc))
}

/// The potential's γ is the extrinsic signal's, whatever the shaping head's own discount
/// (`reward_signals.shaping.gamma`), so that F is potential-based for the task's return.
fn shaping_signal(sh: &ShapingSettings, extrinsic_gamma: f64) -> Shaping {
    Shaping { gamma: extrinsic_gamma, strength: sh.strength, strict: sh.strict }
}

fn finite(name: &str, v: f32, step: u64, run_dir: &Path) -> anyhow::Result<()> {
    if v.is_finite() {
        return Ok(());
    }
    let last =
        checkpoints(run_dir)?.pop().map(|p| p.display().to_string()).unwrap_or_else(|| "none written yet".into());
    anyhow::bail!("{name} became {v} at step {step}; training stopped (last good checkpoint: {last})")
}

fn run_info(o: &TrainOptions, cfg: &TrainerConfig, s: &Scenario) -> RunInfo {
    RunInfo {
        scenario: o.scenario.clone(),
        seed: o.seed,
        factories: o.factories,
        backend: format!("{:?}", o.backend).to_lowercase(),
        trainer_type: format!("{:?}", cfg.file.trainer_type).to_lowercase(),
        obs_len: s.obs_len(),
    }
}

/// Whether `train` with `--resume` can take up the run of `o`: the same config and
/// options, and a newest checkpoint that reads back whole. Errors name what is wrong;
/// errors of the training itself only `train` can tell.
pub fn check_resume(o: &TrainOptions) -> anyhow::Result<()> {
    let cfg = TrainerConfig::load(&o.config)?;
    let s = scenario::load(&o.scenario, o.seed)?;
    let run_dir = o.run_dir();
    check_resumable(&run_dir, &o.config, &cfg.to_yaml()?, &run_info(o, &cfg, &s))?;
    let Some(path) = checkpoints(&run_dir)?.pop() else {
        anyhow::bail!("{} has no checkpoint to resume from", run_dir.display());
    };
    checkpoint::check(&std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?, &path)
}

pub fn train(o: &TrainOptions) -> anyhow::Result<TrainReport> {
    let cfg = TrainerConfig::load(&o.config)?;
    let s = scenario::load(&o.scenario, o.seed)?;
    let run_dir = o.run_dir();
    let info = run_info(o, &cfg, &s);
    let resolved = cfg.to_yaml()?;
    // Everything that can fail on bad input (demo files, the device) fails before the run
    // directory exists, so a corrected retry does not need --resume.
    let max_steps = o.max_steps.unwrap_or(cfg.max_steps);
    let nn_device = device(o.backend)?;
    let mut learner = build(&cfg, &s, &nn_device, o.seed as u64)?;
    let state = if o.resume {
        check_resumable(&run_dir, &o.config, &resolved, &info)?;
        resume(&mut learner, &run_dir)?
    } else {
        fresh_state(&cfg, &learner)
    };
    // The factories too (more than memory holds, a device that cannot allocate them),
    // and a rollout or an update that would make a tensor larger than the device holds.
    let env = training_env(o, &s, &state)?;
    if let Learner::Ppo { ppo, .. } = &learner {
        ppo.ensure_tensors_fit(env.factories(), env.lifters())?;
    }
    if !o.resume {
        create_run_dir(&run_dir, &resolved, &info)?;
    }
    let agents = env.factories() * env.lifters();
    let mut run = Run::start(o, &cfg, env, &mut learner, state, run_dir, max_steps)?;
    let mut interrupted = false;
    while run.state.step < max_steps {
        run.update(&mut learner)?;
        if run.after_update(&learner)? {
            interrupted = true;
            break;
        }
    }
    let report = run.finish(&learner, interrupted)?;
    Ok(TrainReport { device_memory: device_memory(&nn_device, &learner, agents)?, ..report })
}

/// The factories a run trains on from `state` on. A resumed run meets fresh episodes, not
/// a replay of the first ones; staggered starts put every phase of an episode into every
/// buffer.
fn training_env(o: &TrainOptions, s: &Scenario, state: &TrainState) -> anyhow::Result<Box<dyn VecEnv + Send>> {
    let env_seed = o.seed.wrapping_add((state.updates as u32).wrapping_mul(7919));
    let mut training = s.with_seed(env_seed);
    training.config.stagger_starts = true;
    crate::env::make_env(&training, o.factories, o.backend)
}

/// Whether update `updates` labels its rollout with DAgger, which reads the whole state
/// before every decision and so collects on the host.
fn labels_with_dagger(cfg: &TrainerConfig, has_bc: bool, updates: u64) -> bool {
    has_bc && updates < cfg.bc.as_ref().map_or(0, |b| b.dagger_rounds.0)
}

/// The loop's state at the start of a new run.
fn fresh_state(cfg: &TrainerConfig, learner: &Learner) -> TrainState {
    TrainState {
        step: 0,
        updates: 0,
        wall_seconds: 0.0,
        next_summary: cfg.summary_freq,
        next_checkpoint: cfg.checkpoint_interval,
        rngs: vec![],
        sac_update_credit: 0.0,
        network: match learner {
            Learner::Ppo { ppo, .. } => ppo.network.clone(),
            Learner::Sac(s) => s.network.clone(),
        },
    }
}

/// `--resume`: the learner and the loop's state as the run's newest checkpoint left them.
fn resume(learner: &mut Learner, run_dir: &Path) -> anyhow::Result<TrainState> {
    let Some(path) = checkpoints(run_dir)?.pop() else {
        anyhow::bail!("{} has no checkpoint to resume from", run_dir.display());
    };
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let state = restore(learner, &bytes, &format!("checkpoint {}", path.display()))?;
    // Rows after the checkpoint are redone by this process.
    truncate_metrics(run_dir, state.step)?;
    Ok(state)
}

/// The loop's state besides the learner, kept apart so that an iteration can borrow both.
struct Run<'a> {
    o: &'a TrainOptions,
    cfg: &'a TrainerConfig,
    run_dir: PathBuf,
    max_steps: u64,
    agents: usize,
    env: Box<dyn VecEnv>,
    col: Collector,
    bar: Option<indicatif::ProgressBar>,
    started: Instant,
    /// The run's wall time and step count when this process took it over.
    wall_before: f64,
    steps_before: u64,
    state: TrainState,
    window: Window,
    last_row: Option<MetricsRow>,
    metrics: std::fs::File,
    events: tensorboard::EventWriter,
    last_checkpoint_step: u64,
    /// DAgger's labeller, while its rounds last.
    labeller: Option<Labeller>,
    /// Seconds spent in each part of an update, this process.
    phases: BTreeMap<&'static str, f64>,
}

impl<'a> Run<'a> {
    /// The collector and the progress bar on `env` ([`training_env`]), from `state` on.
    fn start(
        o: &'a TrainOptions,
        cfg: &'a TrainerConfig,
        mut env: Box<dyn VecEnv + Send>,
        learner: &mut Learner,
        state: TrainState,
        run_dir: PathBuf,
        max_steps: u64,
    ) -> anyhow::Result<Self> {
        let agents = env.factories() * env.lifters();
        if let Learner::Ppo { ppo, .. } = learner
            && !o.resume
            && ppo.network.normalize
        {
            let first = env.observations()?.to_vec();
            ppo.update_normalizer(&first)?;
        }
        let col = Collector::new(&learner.policy(), env.as_mut())?;
        let bar = match &o.progress {
            Some(b) => {
                b.set_length(max_steps);
                Some(b.clone())
            }
            None => o.show_progress.then(|| crate::env::progress_bar(max_steps, "training")),
        };
        if let Some(b) = &bar {
            b.set_position(state.step.min(max_steps));
        }
        let started = Instant::now();
        let metrics = open_metrics(&run_dir)?;
        let events = tensorboard::EventWriter::create(&run_dir, o.resume.then_some(state.step + 1))?;
        Ok(Run {
            o,
            cfg,
            run_dir,
            max_steps,
            agents,
            env,
            col,
            bar,
            started,
            wall_before: state.wall_seconds,
            steps_before: state.step,
            last_checkpoint_step: state.step,
            state,
            window: Window::default(),
            last_row: None,
            metrics,
            events,
            labeller: None,
            phases: BTreeMap::new(),
        })
    }

    /// One update of either trainer, with the agent steps it took.
    fn update(&mut self, learner: &mut Learner) -> anyhow::Result<()> {
        let progress = self.state.step as f64 / self.max_steps as f64;
        match learner {
            Learner::Ppo { ppo, gail, bc, curiosity, shaping } => {
                self.ppo_update(ppo, gail.as_mut(), bc.as_mut(), curiosity.as_mut(), *shaping, progress)
            }
            Learner::Sac(sac) => self.sac_update(sac, progress),
        }
    }

    /// One PPO update on a fresh rollout, with GAIL's rewards and BC's update when
    /// configured.
    fn ppo_update(
        &mut self,
        ppo: &mut Ppo,
        gail: Option<&mut Gail>,
        mut bc: Option<&mut Bc>,
        curiosity: Option<&mut Curiosity>,
        shaping: Option<Shaping>,
        progress: f64,
    ) -> anyhow::Result<()> {
        let Run { o, cfg, env, col, state, window, run_dir, labeller, phases, .. } = self;
        let mut clock = Instant::now();
        let mut lap = |phase: &'static str| {
            let now = Instant::now();
            *phases.entry(phase).or_default() += (now - clock).as_secs_f64();
            clock = now;
        };
        let labelling = labels_with_dagger(cfg, bc.is_some(), state.updates);
        if labelling && labeller.is_none() {
            *labeller = Some(Labeller::new(env.as_ref()));
        }
        let gpu = env.as_any().downcast_mut::<GpuVecEnv>();
        let mut ro = match (labeller.as_mut().filter(|_| labelling), gpu) {
            // DAgger reads the whole state before every decision: the host rollout.
            (Some(l), _) => ppo.collect_seeing(env.as_mut(), col, Some(&mut |w| l.label(w)))?,
            // --backend gpu: the rollout stays on the simulator's device.
            (None, Some(gpu)) => {
                let obs_on_host = ppo.network.normalize || gail.is_some() || curiosity.is_some() || shaping.is_some();
                crate::learn::algo::ppo::gpu_collect::collect(ppo, gpu, col, obs_on_host)?
            }
            (None, None) => ppo.collect(env.as_mut(), col)?,
        };
        if let (true, Some(l), Some(b)) = (labelling, labeller.as_mut(), bc.as_deref_mut()) {
            let (labels, labels_continuous) = l.take();
            b.add_labelled(&ro.obs, &labels, &labels_continuous, &ro.dones, ro.steps, ro.agents);
        }
        if !labelling {
            *labeller = None;
        }
        lap(if labelling { "rollout with DAgger labels" } else { "rollout" });
        let n_steps = (ro.steps * ro.agents) as u64;
        // As ML-Agents, the normaliser takes in the new observations before the update.
        ppo.update_normalizer(&ro.obs)?;
        // The other signals' rewards, in the order of their value heads.
        let mut head = 1;
        if let Some(g) = gail.as_deref() {
            g.add_rewards(&mut ro, head)?;
            head += 1;
        }
        if let Some(c) = curiosity {
            c.add_rewards(&mut ro, head)?;
            let loss = c.update(&ro, ppo.hyper.batch_size, ppo.hyper.num_epoch)?;
            finite("curiosity loss", loss, state.step, run_dir)?;
            head += 1;
            lap("curiosity");
        }
        if let Some(sh) = shaping {
            sh.add_rewards(&mut ro, head);
        }
        // With every reward in place, the discriminator's update (ML-Agents updates the
        // reward signals after the policy, from the same buffer) and the policy's share
        // nothing: they run on two threads.
        let (batch, epochs) = (ppo.hyper.batch_size, ppo.hyper.num_epoch);
        let (gail_losses, l) =
            rayon::join(|| gail.map(|g| g.update(&ro, batch, epochs)).transpose(), || ppo.update(&ro, progress));
        if let Some(gl) = gail_losses? {
            finite("GAIL loss", gl.loss, state.step, run_dir)?;
            finite("GAIL grad mag loss", gl.grad_mag_loss, state.step, run_dir)?;
            window.add(GAIL, gl.loss);
            window.add(GAIL_GP, gl.grad_mag_loss);
        }
        let mut l = l?;
        if o.poison_update == Some(state.updates + 1) {
            l.policy = f32::NAN;
        }
        finite("policy loss", l.policy, state.step, run_dir)?;
        finite("value loss", l.value, state.step, run_dir)?;
        finite("entropy", l.entropy, state.step, run_dir)?;
        window.add(POLICY, l.policy);
        window.add(VALUE, l.value);
        window.add(ENTROPY, l.entropy);
        window.learning_rate = l.learning_rate;
        lap(if cfg.gail.is_some() { "GAIL and PPO update" } else { "PPO update" });
        if let Some(b) = bc {
            let (model, loss) = b.update(ppo.model.clone(), state.step)?;
            ppo.model = model;
            if let Some(loss) = loss {
                finite("BC loss", loss, state.step, run_dir)?;
                window.add(BC, loss);
            }
            lap("BC");
        }
        state.step += n_steps;
        Ok(())
    }

    /// About 1024 agent steps of SAC, with the updates its `steps_per_update` makes due.
    fn sac_update(&mut self, sac: &mut Sac, progress: f64) -> anyhow::Result<()> {
        let Run { o, env, col, state, window, run_dir, agents, phases, .. } = self;
        let env_steps = 1024usize.div_ceil(*agents).max(1);
        let before = col.stats.agent_steps;
        let clock = Instant::now();
        let l = sac.run(env.as_mut(), col, env_steps, progress)?;
        // SAC interleaves acting and updating, so it is one phase.
        *phases.entry("SAC").or_default() += clock.elapsed().as_secs_f64();
        if l.updates > 0 {
            let mut p = l.policy;
            if o.poison_update == Some(state.updates + 1) {
                p = f32::NAN;
            }
            finite("policy loss", p, state.step, run_dir)?;
            finite("Q loss", l.q, state.step, run_dir)?;
            window.add(POLICY, p);
            window.add(VALUE, l.q);
            window.add(ENTROPY, l.entropy);
        }
        window.learning_rate = sac.hyper.learning_rate_schedule.at(sac.hyper.learning_rate, 1e-10, progress);
        state.step += col.stats.agent_steps - before;
        Ok(())
    }

    /// Counts the update and writes the summary row and the checkpoint that are due; true
    /// when `stop_after_updates` interrupts the run here.
    fn after_update(&mut self, learner: &Learner) -> anyhow::Result<bool> {
        self.state.updates += 1;
        self.state.wall_seconds = self.wall_before + self.started.elapsed().as_secs_f64();
        if let Some(b) = &self.bar {
            b.set_position(self.state.step.min(self.max_steps));
        }
        if self.state.step >= self.state.next_summary || self.state.step >= self.max_steps {
            self.write_summary()?;
        }
        let interrupt = self.o.stop_after_updates.is_some_and(|k| self.state.updates >= k);
        if self.state.step >= self.state.next_checkpoint || self.state.step >= self.max_steps || interrupt {
            while self.state.next_checkpoint <= self.state.step {
                self.state.next_checkpoint += self.cfg.checkpoint_interval;
            }
            save_checkpoint(learner, &mut self.state, &self.run_dir, self.cfg.keep_checkpoints)?;
            self.last_checkpoint_step = self.state.step;
        }
        Ok(interrupt)
    }

    /// Appends the window's row to `metrics.csv` and starts the next window.
    fn write_summary(&mut self) -> anyhow::Result<()> {
        let stats = self.col.take_stats();
        let period = self.env.scenario().params.decision_period;
        let row = summary_row(&self.state, &stats, &self.window, period);
        if let Some(b) = &self.bar {
            let r = if row.mean_reward.is_nan() { "—".to_string() } else { format!("{:.2}", row.mean_reward) };
            b.set_message(format!(
                "training · mean reward {r} · {:.2} bricks/lifter/5 min",
                row.bricks_per_lifter_5min
            ));
        }
        append_metrics(&mut self.metrics, &row, &self.run_dir)?;
        self.events.write_row(&row)?;
        self.last_row = Some(row);
        self.window = Window::default();
        while self.state.next_summary <= self.state.step {
            self.state.next_summary += self.cfg.summary_freq;
        }
        Ok(())
    }

    /// Leaves a finished run's last checkpoint, `policy.bin` and curves; an interrupted run
    /// keeps only its checkpoints, as a killed one would.
    fn finish(self, learner: &Learner, interrupted: bool) -> anyhow::Result<TrainReport> {
        let Run {
            o,
            cfg,
            mut state,
            run_dir,
            bar,
            started,
            steps_before,
            last_row,
            last_checkpoint_step,
            env,
            phases,
            ..
        } = self;
        if !interrupted {
            if last_checkpoint_step != state.step {
                save_checkpoint(learner, &mut state, &run_dir, cfg.keep_checkpoints)?;
            }
            learner.policy().save(&run_dir.join("policy.bin"), &o.scenario)?;
            let rows = read_metrics(&run_dir)?;
            if !rows.is_empty() {
                curves::write_curves(&run_dir.join("curves.png"), &[curves::Curves { name: &o.run_id, rows: &rows }])?;
            }
        }
        if let Some(b) = bar.filter(|_| o.progress.is_none()) {
            b.finish_and_clear();
        }
        let seconds = started.elapsed().as_secs_f64();
        let decisions_per_s = (state.step - steps_before) as f64 / seconds.max(1e-9);
        Ok(TrainReport {
            run_dir,
            steps: state.step,
            updates: state.updates,
            seconds,
            decisions_per_s,
            agent_steps_per_s: decisions_per_s * env.scenario().params.decision_period as f64,
            phases: PHASE_ORDER.iter().filter_map(|&p| phases.get(p).map(|&t| (p.to_string(), t))).collect(),
            last_row,
            interrupted,
            device_memory: None,
        })
    }
}

/// [`DeviceMemory`] of `learner`'s run on `device` with `agents` agents; `None` on the CPU
/// backends.
fn device_memory(
    device: &burn::prelude::Device,
    learner: &Learner,
    agents: usize,
) -> anyhow::Result<Option<DeviceMemory>> {
    let Some(reserved) = crate::learn::nn::device::reserved_memory(device, false)? else { return Ok(None) };
    let (planned, memory) = match learner {
        Learner::Ppo { ppo, .. } => {
            (Some(ppo.planned_update_bytes(ppo.rollout_steps(agents), agents)), ppo.limits.memory)
        }
        Learner::Sac(_) => (None, crate::learn::nn::device::device_limits(device).memory),
    };
    Ok(Some(DeviceMemory { reserved, planned, memory }))
}

/// The parts of an update, in the loop's order.
const PHASE_ORDER: &[&str] =
    &["rollout", "rollout with DAgger labels", "SAC", "curiosity", "PPO update", "GAIL and PPO update", "BC"];

/// The summary of a window; `period` steps make a decision (what the trainer counts).
fn summary_row(state: &TrainState, stats: &EpisodeStats, w: &Window, period: u32) -> MetricsRow {
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let lengths: Vec<f64> = stats.lengths.iter().map(|&x| x as f64).collect();
    let per_agent_step = |x: f64| if stats.agent_steps == 0 { f64::NAN } else { x / stats.agent_steps as f64 };
    MetricsRow {
        step: state.step,
        wall_seconds: state.wall_seconds,
        mean_reward: mean(&stats.returns),
        episode_length: mean(&lengths),
        bricks_per_lifter_5min: per_agent_step(stats.delivered as f64) * (3000 / period) as f64,
        reward_per_step: per_agent_step(stats.reward_sum),
        policy_loss: w.mean(POLICY),
        value_loss: w.mean(VALUE),
        entropy: w.mean(ENTROPY),
        gail_loss: w.mean(GAIL),
        gail_grad_mag_loss: w.mean(GAIL_GP),
        bc_loss: w.mean(BC),
        learning_rate: w.learning_rate,
    }
}
