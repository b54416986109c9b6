//! `lifters train`: the training loop around PPO (with GAIL and BC) or SAC, and the run
//! directory it leaves behind (`docs/learning.md`):
//!
//! ```text
//! runs/R/config.yaml        the resolved trainer config (every key filled in)
//! runs/R/run.json           scenario, seed, factories, backend
//! runs/R/metrics.csv        one row every summary_freq agent steps
//! runs/R/checkpoints/*.ckpt every checkpoint_interval agent steps, written atomically
//! runs/R/policy.bin         the final policy
//! ```
//!
//! `--resume` reloads the newest checkpoint (networks, optimizer moments, normaliser,
//! random states, step count), drops metrics rows written after it and continues. The
//! factories restart from fresh episodes: their state is not part of a checkpoint.

use super::adam::{Adam, AdamConfig, AdamState};
use super::bc::Bc;
use super::binfile::{read_sections, write_atomic, write_sections};
use super::config::{Algorithm, TrainerConfig};
use super::demos::Demos;
use super::device::device;
use super::gail::Gail;
use super::model::{ActorCritic, NetworkConfig};
use super::policy::{Policy, load_module, module_bytes};
use super::ppo::{Collector, EpisodeStats, Ppo, Signal};
use super::sac::{Sac, Temperature, TwinQ};
use crate::env::Backend;
use crate::sim::scenario::{self, Scenario};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

const CKPT_MAGIC: &[u8; 8] = b"LFTRCKPT";
const CKPT_VERSION: u32 = 1;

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
            stop_after_updates: None,
            poison_update: None,
        }
    }
    pub fn run_dir(&self) -> PathBuf {
        self.runs_dir.join(&self.run_id)
    }
}

/// What `run.json` records about a run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunInfo {
    pub scenario: String,
    pub seed: u32,
    pub factories: usize,
    pub backend: String,
    pub trainer_type: String,
    pub obs_len: usize,
}

/// One row of `metrics.csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricsRow {
    pub step: u64,
    pub wall_seconds: f64,
    /// Mean return of the episodes completed since the last row (NaN when none were).
    pub mean_reward: f64,
    pub episode_length: f64,
    /// Bricks delivered per lifter per 3000 steps (five minutes), over the window.
    pub bricks_per_lifter_5min: f64,
    /// Mean extrinsic reward per agent step over the window.
    pub reward_per_step: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub gail_loss: f64,
    pub gail_grad_mag_loss: f64,
    pub bc_loss: f64,
    pub learning_rate: f64,
}

pub const METRICS_HEADER: &str = "step,wall_seconds,mean_reward,episode_length,bricks_per_lifter_5min,reward_per_step,policy_loss,value_loss,entropy,gail_loss,gail_grad_mag_loss,bc_loss,learning_rate";

fn field(v: f64) -> String {
    if v.is_nan() { String::new() } else { format!("{v}") }
}

impl MetricsRow {
    pub fn csv(&self) -> String {
        let v = [
            self.wall_seconds,
            self.mean_reward,
            self.episode_length,
            self.bricks_per_lifter_5min,
            self.reward_per_step,
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.gail_loss,
            self.gail_grad_mag_loss,
            self.bc_loss,
            self.learning_rate,
        ];
        let mut s = self.step.to_string();
        for x in v {
            s.push(',');
            s.push_str(&field(x));
        }
        s
    }

    pub fn parse(line: &str) -> anyhow::Result<MetricsRow> {
        let f: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(f.len() == 13, "metrics row has {} fields, expected 13: {line}", f.len());
        let num = |s: &str| -> anyhow::Result<f64> {
            if s.is_empty() {
                Ok(f64::NAN)
            } else {
                s.parse::<f64>().with_context(|| format!("bad number `{s}` in metrics row"))
            }
        };
        Ok(MetricsRow {
            step: f[0].parse().with_context(|| format!("bad step `{}` in metrics row", f[0]))?,
            wall_seconds: num(f[1])?,
            mean_reward: num(f[2])?,
            episode_length: num(f[3])?,
            bricks_per_lifter_5min: num(f[4])?,
            reward_per_step: num(f[5])?,
            policy_loss: num(f[6])?,
            value_loss: num(f[7])?,
            entropy: num(f[8])?,
            gail_loss: num(f[9])?,
            gail_grad_mag_loss: num(f[10])?,
            bc_loss: num(f[11])?,
            learning_rate: num(f[12])?,
        })
    }
}

/// Reads a run's metrics.
pub fn read_metrics(run_dir: &Path) -> anyhow::Result<Vec<MetricsRow>> {
    let path = run_dir.join("metrics.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    anyhow::ensure!(lines.next() == Some(METRICS_HEADER), "{} does not start with the metrics header", path.display());
    lines.filter(|l| !l.is_empty()).map(MetricsRow::parse).collect()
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
    Ppo { ppo: Box<Ppo>, gail: Option<Gail>, bc: Option<Bc> },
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

/// What the checkpoint's `state` section holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct TrainState {
    step: u64,
    updates: u64,
    wall_seconds: f64,
    next_summary: u64,
    next_checkpoint: u64,
    rngs: Vec<u64>,
    sac_update_credit: f64,
    network: NetworkConfig,
}

#[derive(Clone, Debug)]
pub struct TrainReport {
    pub run_dir: PathBuf,
    pub steps: u64,
    pub updates: u64,
    pub seconds: f64,
    /// Agent steps per second of this process's training (simulation + learning).
    pub agent_steps_per_s: f64,
    pub last_row: Option<MetricsRow>,
    /// True when `stop_after_updates` ended the run early.
    pub interrupted: bool,
}

fn load_demos(path: &str, s: &Scenario) -> anyhow::Result<Arc<Demos>> {
    let d = Demos::load(Path::new(path))?;
    d.check_matches(s, &format!("demo file {path}"))?;
    Ok(Arc::new(d))
}

fn build(cfg: &TrainerConfig, s: &Scenario, nn_device: &burn::prelude::Device, seed: u64) -> anyhow::Result<Learner> {
    let mut signals = vec![Signal { name: "extrinsic", gamma: cfg.extrinsic.gamma }];
    if let Some(g) = &cfg.gail {
        signals.push(Signal { name: "gail", gamma: g.gamma });
    }
    let network = NetworkConfig {
        obs_len: s.obs_len(),
        action_dim: s.action_dim(),
        continuous: s.params.continuous != 0,
        hidden_units: cfg.hidden_units,
        num_layers: cfg.num_layers,
        value_heads: signals.len(),
        normalize: cfg.normalize,
        memory_size: cfg.memory_size,
        seed,
    };
    match &cfg.algorithm {
        Algorithm::Ppo(h) => {
            let mut ppo = Ppo::new(h.clone(), signals, network, nn_device, seed)?;
            ppo.time_horizon = cfg.time_horizon;
            ppo.sequence_length = if cfg.memory_size > 0 { cfg.sequence_length } else { 1 };
            ppo.extrinsic_strength = cfg.extrinsic.strength as f32;
            let gail = match &cfg.gail {
                Some(g) => Some(Gail::new(
                    load_demos(&g.demo_path, s)?,
                    g.strength,
                    g.use_actions,
                    g.learning_rate,
                    g.encoding_size.0 as usize,
                    seed,
                    nn_device,
                )),
                None => None,
            };
            let bc = match &cfg.bc {
                Some(b) => {
                    let demos = load_demos(&b.demo_path, s)?;
                    let samples =
                        if b.samples_per_update.0 == 0 { demos.samples() } else { b.samples_per_update.0 as usize };
                    Some(Bc::new(
                        demos,
                        h.learning_rate,
                        b.strength,
                        b.steps.0,
                        b.batch_size.map(|x| x.0 as usize).unwrap_or(h.batch_size),
                        b.num_epoch.map(|x| x.0 as usize).unwrap_or(h.num_epoch),
                        samples,
                        ppo.sequence_length,
                        seed,
                    ))
                }
                None => None,
            };
            Ok(Learner::Ppo { ppo: Box::new(ppo), gail, bc })
        }
        Algorithm::Sac(h) => {
            anyhow::ensure!(cfg.gail.is_none(), "trainer config: reward_signals.gail is implemented for PPO only");
            let mut sac = Sac::new(h.clone(), network, cfg.extrinsic.gamma, nn_device, seed)?;
            sac.reward_strength = cfg.extrinsic.strength as f32;
            Ok(Learner::Sac(Box::new(sac)))
        }
    }
}

fn checkpoint_bytes(learner: &Learner, state: &TrainState) -> anyhow::Result<Vec<u8>> {
    let mut sections: Vec<(&str, Vec<u8>)> = vec![("state", serde_json::to_vec(state)?)];
    match learner {
        Learner::Ppo { ppo, gail, bc } => {
            sections.push(("policy", module_bytes(&ppo.model)?));
            sections.push(("policy_adam", ppo.optim.state()?.to_bytes()));
            if let Some(g) = gail {
                sections.push(("gail_disc", module_bytes(&g.disc)?));
                sections.push(("gail_adam", g.optim.state()?.to_bytes()));
            }
            if let Some(b) = bc {
                sections.push(("bc_adam", b.optim.state()?.to_bytes()));
            }
        }
        Learner::Sac(s) => {
            sections.push(("policy", module_bytes(&s.actor)?));
            sections.push(("policy_adam", s.actor_optim.state()?.to_bytes()));
            sections.push(("sac_critics", module_bytes(&s.critics)?));
            sections.push(("sac_targets", module_bytes(&s.targets)?));
            sections.push(("sac_temperature", module_bytes(&s.temperature)?));
            sections.push(("sac_critic_adam", s.critic_optim.state()?.to_bytes()));
            sections.push(("sac_alpha_adam", s.alpha_optim.state()?.to_bytes()));
        }
    }
    Ok(write_sections(CKPT_MAGIC, CKPT_VERSION, &sections))
}

/// Equal but for the initialisation seed.
fn same_shape(a: &NetworkConfig, b: &NetworkConfig) -> bool {
    NetworkConfig { seed: 0, ..a.clone() } == NetworkConfig { seed: 0, ..b.clone() }
}

fn restore(learner: &mut Learner, bytes: &[u8], what: &str) -> anyhow::Result<TrainState> {
    let sections = read_sections(bytes, CKPT_MAGIC, CKPT_VERSION, what)?;
    let get = |name: &str| {
        sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| anyhow::anyhow!("{what} has no `{name}` section"))
    };
    let state: TrainState =
        serde_json::from_slice(get("state")?).with_context(|| format!("{what}: bad state section"))?;
    let adam = |name: &str, config: AdamConfig, device: &burn::prelude::Device| -> anyhow::Result<Adam> {
        Ok(Adam::load(config, &AdamState::from_bytes(get(name)?, what)?, device))
    };
    match learner {
        Learner::Ppo { ppo, gail, bc } => {
            anyhow::ensure!(
                same_shape(&state.network, &ppo.network),
                "{what} holds a network of another shape than this config builds"
            );
            let fresh = ActorCritic::new(&ppo.network, &ppo.device)?;
            ppo.model = load_module(fresh, get("policy")?, what)?;
            ppo.optim = adam("policy_adam", ppo.optim.config, &ppo.device)?;
            ppo.rng.state = state.rngs[0];
            if let Some(g) = gail {
                g.disc = load_module(g.disc.clone(), get("gail_disc")?, what)?;
                g.optim = adam("gail_adam", g.optim.config, &g.device)?;
                g.rng.state = state.rngs[1];
            }
            if let Some(b) = bc {
                let device = ppo.device.clone();
                b.optim = adam("bc_adam", b.optim.config, &device)?;
                b.rng.state = state.rngs[2];
            }
        }
        Learner::Sac(s) => {
            anyhow::ensure!(
                same_shape(&state.network, &s.network),
                "{what} holds a network of another shape than this config builds"
            );
            let fresh = ActorCritic::new(&s.network, &s.device)?;
            s.actor = load_module(fresh, get("policy")?, what)?;
            s.critics = load_module::<TwinQ>(s.critics.clone(), get("sac_critics")?, what)?;
            s.targets = load_module::<TwinQ>(s.targets.clone(), get("sac_targets")?, what)?;
            s.temperature = load_module::<Temperature>(s.temperature.clone(), get("sac_temperature")?, what)?;
            s.actor_optim = adam("policy_adam", s.actor_optim.config, &s.device)?;
            s.critic_optim = adam("sac_critic_adam", s.critic_optim.config, &s.device)?;
            s.alpha_optim = adam("sac_alpha_adam", s.alpha_optim.config, &s.device)?;
            s.rng.state = state.rngs[0];
            s.update_credit = state.sac_update_credit;
        }
    }
    Ok(state)
}

/// Checkpoint files of a run, oldest first.
pub fn checkpoints(run_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let dir = run_dir.join("checkpoints");
    if !dir.exists() {
        return Ok(vec![]);
    }
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .collect();
    v.sort();
    Ok(v)
}

fn finite(name: &str, v: f32, step: u64, run_dir: &Path) -> anyhow::Result<()> {
    if v.is_finite() {
        return Ok(());
    }
    let last =
        checkpoints(run_dir)?.pop().map(|p| p.display().to_string()).unwrap_or_else(|| "none written yet".into());
    anyhow::bail!("{name} became {v} at step {step}; training stopped (last good checkpoint: {last})")
}

pub fn train(o: &TrainOptions) -> anyhow::Result<TrainReport> {
    let cfg = TrainerConfig::load(&o.config)?;
    let s = scenario::load(&o.scenario, o.seed)?;
    let run_dir = o.run_dir();
    let info = RunInfo {
        scenario: o.scenario.clone(),
        seed: o.seed,
        factories: o.factories,
        backend: format!("{:?}", o.backend).to_lowercase(),
        trainer_type: format!("{:?}", cfg.file.trainer_type).to_lowercase(),
        obs_len: s.obs_len(),
    };
    let resolved = cfg.to_yaml()?;
    // Everything that can fail on bad input (demo files, the device) fails before the run
    // directory exists, so a corrected retry does not need --resume.
    let max_steps = o.max_steps.unwrap_or(cfg.max_steps);
    let nn_device = device(o.backend)?;
    let mut learner = build(&cfg, &s, &nn_device, o.seed as u64)?;
    if o.resume {
        let saved = std::fs::read_to_string(run_dir.join("config.yaml"))
            .with_context(|| format!("--resume: no run at {}", run_dir.display()))?;
        anyhow::ensure!(
            saved == resolved,
            "--resume: {} resolves differently from the run's {}; resume with the same config",
            o.config.display(),
            run_dir.join("config.yaml").display()
        );
        let saved: RunInfo = serde_json::from_str(
            &std::fs::read_to_string(run_dir.join("run.json"))
                .with_context(|| format!("--resume: {} has no run.json", run_dir.display()))?,
        )?;
        anyhow::ensure!(
            saved.scenario == info.scenario && saved.seed == info.seed,
            "--resume: the run was started with --scenario {} --seed {}",
            saved.scenario,
            saved.seed
        );
    } else {
        anyhow::ensure!(
            !run_dir.exists(),
            "run directory {} already exists; pass --resume to continue it or choose another --run-id",
            run_dir.display()
        );
        std::fs::create_dir_all(run_dir.join("checkpoints"))
            .with_context(|| format!("cannot create {}", run_dir.display()))?;
        write_atomic(&run_dir.join("config.yaml"), resolved.as_bytes())?;
        write_atomic(&run_dir.join("run.json"), serde_json::to_string_pretty(&info)?.as_bytes())?;
        write_atomic(&run_dir.join("metrics.csv"), format!("{METRICS_HEADER}\n").as_bytes())?;
    }
    let mut state = TrainState {
        step: 0,
        updates: 0,
        wall_seconds: 0.0,
        next_summary: cfg.summary_freq,
        next_checkpoint: cfg.checkpoint_interval,
        rngs: vec![],
        sac_update_credit: 0.0,
        network: match &learner {
            Learner::Ppo { ppo, .. } => ppo.network.clone(),
            Learner::Sac(s) => s.network.clone(),
        },
    };
    if o.resume {
        let Some(path) = checkpoints(&run_dir)?.pop() else {
            anyhow::bail!("--resume: {} has no checkpoint to resume from", run_dir.display());
        };
        let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
        state = restore(&mut learner, &bytes, &format!("checkpoint {}", path.display()))?;
        // Rows after the checkpoint are redone by this process.
        let kept: Vec<MetricsRow> = read_metrics(&run_dir)?.into_iter().filter(|r| r.step <= state.step).collect();
        let mut text = format!("{METRICS_HEADER}\n");
        for r in &kept {
            text.push_str(&r.csv());
            text.push('\n');
        }
        write_atomic(&run_dir.join("metrics.csv"), text.as_bytes())?;
    }
    // A resumed run meets fresh episodes, not a replay of the first ones.
    let env_seed = o.seed.wrapping_add((state.updates as u32).wrapping_mul(7919));
    let mut env = crate::env::make_env(&s.with_seed(env_seed), o.factories, o.backend)?;
    let agents = o.factories * s.lifters();
    if let Learner::Ppo { ppo, .. } = &mut learner
        && !o.resume
        && ppo.network.normalize
    {
        let first = env.observations()?.to_vec();
        ppo.update_normalizer(&first)?;
    }
    let mut col = Collector::new(&learner.policy(), env.as_mut())?;
    let bar = o.show_progress.then(|| {
        let b = crate::env::progress_bar(max_steps, "training");
        b.set_position(state.step.min(max_steps));
        b
    });
    let started = Instant::now();
    let wall_before = state.wall_seconds;
    let steps_before = state.step;
    let mut window = Window::default();
    let mut last_row = None;
    let mut metrics = std::fs::OpenOptions::new()
        .append(true)
        .open(run_dir.join("metrics.csv"))
        .with_context(|| format!("cannot append to {}", run_dir.join("metrics.csv").display()))?;
    let mut interrupted = false;
    let mut last_checkpoint_step = state.step;
    while state.step < max_steps {
        let progress = state.step as f64 / max_steps as f64;
        match &mut learner {
            Learner::Ppo { ppo, gail, bc } => {
                // --backend gpu: the rollout stays on the simulator's device.
                let mut ro = match env.as_any().downcast_mut::<crate::gpu::GpuVecEnv>() {
                    Some(gpu) => super::gpu_rollout::collect(ppo, gpu, &mut col)?,
                    None => ppo.collect(env.as_mut(), &mut col)?,
                };
                let n_steps = (ro.steps * ro.agents) as u64;
                if let Some(g) = gail.as_mut() {
                    g.add_rewards(&mut ro, 1)?;
                    let l = g.update(&ro, ppo.hyper.batch_size, ppo.hyper.num_epoch)?;
                    finite("GAIL loss", l.loss, state.step, &run_dir)?;
                    finite("GAIL grad mag loss", l.grad_mag_loss, state.step, &run_dir)?;
                    window.add(GAIL, l.loss);
                    window.add(GAIL_GP, l.grad_mag_loss);
                }
                let mut l = ppo.update(&ro, progress)?;
                if o.poison_update == Some(state.updates + 1) {
                    l.policy = f32::NAN;
                }
                finite("policy loss", l.policy, state.step, &run_dir)?;
                finite("value loss", l.value, state.step, &run_dir)?;
                finite("entropy", l.entropy, state.step, &run_dir)?;
                window.add(POLICY, l.policy);
                window.add(VALUE, l.value);
                window.add(ENTROPY, l.entropy);
                window.learning_rate = l.learning_rate;
                if let Some(b) = bc.as_mut() {
                    let (model, loss) = b.update(ppo.model.clone(), state.step)?;
                    ppo.model = model;
                    if let Some(loss) = loss {
                        finite("BC loss", loss, state.step, &run_dir)?;
                        window.add(BC, loss);
                    }
                }
                ppo.update_normalizer(&ro.obs)?;
                state.step += n_steps;
            }
            Learner::Sac(sac) => {
                let env_steps = 1024usize.div_ceil(agents).max(1);
                let before = col.stats.agent_steps;
                let l = sac.run(env.as_mut(), &mut col, env_steps, progress)?;
                if l.updates > 0 {
                    let mut p = l.policy;
                    if o.poison_update == Some(state.updates + 1) {
                        p = f32::NAN;
                    }
                    finite("policy loss", p, state.step, &run_dir)?;
                    finite("Q loss", l.q, state.step, &run_dir)?;
                    window.add(POLICY, p);
                    window.add(VALUE, l.q);
                    window.add(ENTROPY, l.entropy);
                }
                window.learning_rate = sac.hyper.learning_rate_schedule.at(sac.hyper.learning_rate, 1e-10, progress);
                state.step += col.stats.agent_steps - before;
            }
        }
        state.updates += 1;
        state.wall_seconds = wall_before + started.elapsed().as_secs_f64();
        if let Some(b) = &bar {
            b.set_position(state.step.min(max_steps));
        }
        if state.step >= state.next_summary || state.step >= max_steps {
            let stats = col.take_stats();
            let row = summary_row(&state, &stats, &window);
            if let Some(b) = &bar {
                let r = if row.mean_reward.is_nan() { "—".to_string() } else { format!("{:.2}", row.mean_reward) };
                b.set_message(format!(
                    "training · mean reward {r} · {:.2} bricks/lifter/5 min",
                    row.bricks_per_lifter_5min
                ));
            }
            use std::io::Write;
            writeln!(metrics, "{}", row.csv())
                .with_context(|| format!("writing {}", run_dir.join("metrics.csv").display()))?;
            last_row = Some(row);
            window = Window::default();
            while state.next_summary <= state.step {
                state.next_summary += cfg.summary_freq;
            }
        }
        let interrupt = o.stop_after_updates.is_some_and(|k| state.updates >= k);
        if state.step >= state.next_checkpoint || state.step >= max_steps || interrupt {
            while state.next_checkpoint <= state.step {
                state.next_checkpoint += cfg.checkpoint_interval;
            }
            save_checkpoint(&learner, &mut state, &run_dir, cfg.keep_checkpoints)?;
            last_checkpoint_step = state.step;
        }
        if interrupt {
            interrupted = true;
            break;
        }
    }
    if !interrupted {
        if last_checkpoint_step != state.step {
            save_checkpoint(&learner, &mut state, &run_dir, cfg.keep_checkpoints)?;
        }
        learner.policy().save(&run_dir.join("policy.bin"), &o.scenario)?;
        let rows = read_metrics(&run_dir)?;
        if !rows.is_empty() {
            super::curves::write_curves(
                &run_dir.join("curves.png"),
                &[super::curves::Curves { name: &o.run_id, rows: &rows }],
            )?;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let seconds = started.elapsed().as_secs_f64();
    Ok(TrainReport {
        run_dir,
        steps: state.step,
        updates: state.updates,
        seconds,
        agent_steps_per_s: (state.step - steps_before) as f64 / seconds.max(1e-9),
        last_row,
        interrupted,
    })
}

fn summary_row(state: &TrainState, stats: &EpisodeStats, w: &Window) -> MetricsRow {
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let lengths: Vec<f64> = stats.lengths.iter().map(|&x| x as f64).collect();
    let per_agent_step = |x: f64| if stats.agent_steps == 0 { f64::NAN } else { x / stats.agent_steps as f64 };
    MetricsRow {
        step: state.step,
        wall_seconds: state.wall_seconds,
        mean_reward: mean(&stats.returns),
        episode_length: mean(&lengths),
        bricks_per_lifter_5min: per_agent_step(stats.delivered as f64) * 3000.0,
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

fn save_checkpoint(learner: &Learner, state: &mut TrainState, run_dir: &Path, keep: usize) -> anyhow::Result<()> {
    state.rngs = match learner {
        Learner::Ppo { ppo, gail, bc } => {
            vec![ppo.rng.state, gail.as_ref().map_or(0, |g| g.rng.state), bc.as_ref().map_or(0, |b| b.rng.state)]
        }
        Learner::Sac(s) => vec![s.rng.state],
    };
    if let Learner::Sac(s) = learner {
        state.sac_update_credit = s.update_credit;
    }
    let path = run_dir.join("checkpoints").join(format!("step-{:012}.ckpt", state.step));
    write_atomic(&path, &checkpoint_bytes(learner, state)?)?;
    let all = checkpoints(run_dir)?;
    if all.len() > keep {
        for old in &all[..all.len() - keep] {
            std::fs::remove_file(old).with_context(|| format!("removing old checkpoint {}", old.display()))?;
        }
    }
    Ok(())
}

/// A run's `run.json`: its scenario, seed, factories, backend and trainer type.
pub fn read_run_info(run_dir: &Path) -> anyhow::Result<RunInfo> {
    let path = run_dir.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("no run at {} (run.json missing)", run_dir.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a run.json of this version", path.display()))
}

/// The policy a run produced: `policy.bin`, or the newest checkpoint's policy while the
/// run has not finished.
pub fn load_run_policy(run_dir: &Path, device: &burn::prelude::Device) -> anyhow::Result<(Policy, RunInfo)> {
    let info = read_run_info(run_dir)?;
    let final_policy = run_dir.join("policy.bin");
    if final_policy.exists() {
        return Ok((Policy::load(&final_policy, device)?.0, info));
    }
    let Some(path) = checkpoints(run_dir)?.pop() else {
        anyhow::bail!("run {} has neither a policy.bin nor a checkpoint yet", run_dir.display());
    };
    let what = format!("checkpoint {}", path.display());
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let sections = read_sections(&bytes, CKPT_MAGIC, CKPT_VERSION, &what)?;
    let get = |name: &str| {
        sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| anyhow::anyhow!("{what} has no `{name}` section"))
    };
    let state: TrainState =
        serde_json::from_slice(get("state")?).with_context(|| format!("{what}: bad state section"))?;
    let model = load_module(ActorCritic::new(&state.network, device)?, get("policy")?, &what)?;
    Ok((Policy::new(state.network, model), info))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::device::{DEFAULT_CPU, cpu_device};
    use crate::learn::testbed::one_bay;
    use crate::sim::vecenv::{CpuVecEnv, VecEnv};

    fn probs(p: &Policy, obs: &[f32]) -> Vec<f32> {
        let n = obs.len() / p.config.obs_len;
        crate::learn::model::probabilities(
            p.model.policy_out(crate::learn::tensor2(obs, n, p.config.obs_len, &p.device), None).0,
        )
        .unwrap()
    }

    /// One more PPO (+ GAIL + BC) update on `ro`, with every random stream at the state the
    /// test's checkpoint records.
    fn one_more_update(l: &mut Learner, mut ro: crate::learn::ppo::Rollout) {
        let Learner::Ppo { ppo, gail, bc } = l else { unreachable!("a PPO learner") };
        ppo.rng.state = 11;
        if let Some(g) = gail.as_mut() {
            g.rng.state = 12;
            g.add_rewards(&mut ro, 1).unwrap();
            g.update(&ro, 64, 1).unwrap();
        }
        ppo.update(&ro, 0.5).unwrap();
        if let Some(b) = bc.as_mut() {
            b.rng.state = 13;
            ppo.model = b.update(ppo.model.clone(), 0).unwrap().0;
        }
    }

    #[test]
    fn a_training_checkpoint_restores_the_policy_and_its_optimizer_exactly() {
        let s = one_bay(50);
        let dev = cpu_device(DEFAULT_CPU);
        let demo_path = std::env::temp_dir().join(format!("lifters-ckpt-demo-{}.demo", std::process::id()));
        crate::learn::demos::Demos::record(&s, 1, |_| {}).unwrap().save(&demo_path).unwrap();
        let with_gail_and_bc = format!(
            "behaviors:\n  L:\n    trainer_type: ppo\n    hyperparameters:\n      batch_size: 64\n      buffer_size: 128\n      num_epoch: 1\n    network_settings:\n      hidden_units: 16\n    reward_signals:\n      extrinsic:\n        gamma: 0.99\n      gail:\n        demo_path: {0}\n        strength: 0.5\n    behavioral_cloning:\n      demo_path: {0}\n      strength: 0.5\n      samples_per_update: 128\n",
            demo_path.display()
        );
        for yaml in [
            "behaviors:\n  L:\n    trainer_type: ppo\n    hyperparameters:\n      batch_size: 64\n      buffer_size: 128\n      num_epoch: 1\n    network_settings:\n      hidden_units: 16\n      normalize: true\n",
            with_gail_and_bc.as_str(),
            "behaviors:\n  L:\n    trainer_type: sac\n    hyperparameters:\n      batch_size: 32\n      buffer_size: 1000\n      steps_per_update: 4\n    network_settings:\n      hidden_units: 16\n",
        ] {
            let cfg = TrainerConfig::parse(yaml, "t").unwrap();
            let mut a = build(&cfg, &s, &dev, 1).unwrap();
            let mut env = CpuVecEnv::new(&s, 4).unwrap();
            let mut col = Collector::new(&a.policy(), &mut env).unwrap();
            match &mut a {
                Learner::Ppo { ppo, .. } => {
                    let ro = ppo.collect(&mut env, &mut col).unwrap();
                    ppo.update_normalizer(&ro.obs).unwrap();
                    // Every optimizer (PPO's, GAIL's, BC's) then has moments to restore.
                    one_more_update(&mut a, ro);
                }
                Learner::Sac(sac) => {
                    sac.run(&mut env, &mut col, 40, 0.0).unwrap();
                }
            }
            let state = TrainState {
                step: 7,
                updates: 1,
                wall_seconds: 1.5,
                next_summary: 9,
                next_checkpoint: 9,
                rngs: vec![11, 12, 13],
                sac_update_credit: 2.0,
                network: a.policy().config,
            };
            let bytes = checkpoint_bytes(&a, &state).unwrap();
            // A learner built from another seed becomes the checkpointed one.
            let mut b = build(&cfg, &s, &dev, 99).unwrap();
            let obs = env.observations().unwrap().to_vec();
            assert_ne!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "{yaml}");
            let back = restore(&mut b, &bytes, "ckpt").unwrap();
            assert_eq!((back.step, back.updates), (7, 1));
            assert_eq!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "{yaml}");
            match (&a, &b) {
                (Learner::Ppo { ppo: x, .. }, Learner::Ppo { ppo: y, .. }) => {
                    assert!(x.optim.steps > 0);
                    assert_eq!(x.optim.state().unwrap(), y.optim.state().unwrap());
                    assert_eq!(y.rng.state, 11);
                }
                (Learner::Sac(x), Learner::Sac(y)) => {
                    assert!(x.critic_optim.steps > 0);
                    assert_eq!(x.critic_optim.state().unwrap(), y.critic_optim.state().unwrap());
                    assert_eq!(y.update_credit, 2.0);
                }
                _ => unreachable!(),
            }
            if let Learner::Ppo { ppo, .. } = &mut a {
                // Both learners take one more identical update: equal probabilities after it
                // mean every optimizer's moments (and GAIL's discriminator) came back
                // attached to the right parameters, not merely that they serialised.
                let ro = ppo.collect(&mut env, &mut col).unwrap();
                one_more_update(&mut a, ro.clone());
                one_more_update(&mut b, ro);
                assert_eq!(probs(&a.policy(), &obs), probs(&b.policy(), &obs), "after one more update: {yaml}");
                if let (Learner::Ppo { gail: Some(x), .. }, Learner::Ppo { gail: Some(y), .. }) = (&a, &b) {
                    assert!(
                        module_bytes(&x.disc).unwrap() == module_bytes(&y.disc).unwrap(),
                        "GAIL's discriminator after one more update differs"
                    );
                }
            }
            let mut damaged = bytes.clone();
            let k = damaged.len() / 2;
            damaged[k] ^= 1;
            let e = restore(&mut b, &damaged, "ckpt").expect_err("a damaged checkpoint is refused").to_string();
            assert!(e.contains("corrupted"), "{e}");
        }
        let _ = std::fs::remove_file(&demo_path);
    }
}
