//! What every driver of factories shares (`simulate`, `render`, `eval`, `record-demos`,
//! training): the choice of simulation path, building a vector environment on it, the
//! process's one GPU device, and one rollout loop that any [`Actor`] drives — random
//! actions, the scripted demonstrator, or a trained policy (`learn::infer::policy::PolicyActor`).

pub mod gym;

use crate::choice::Choice;
use crate::demonstrator::Demonstrator;
use crate::gpu::{GpuContext, GpuVecEnv};
use crate::sim::scenario::Scenario;
use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Which simulation path steps the factories.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The plain-Rust reference path, parallel over factories.
    #[default]
    Cpu,
    /// WGSL compute shaders through wgpu.
    Gpu,
}

impl Choice for Backend {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (Backend::Cpu, "cpu", "The plain-Rust reference path, parallel over factories"),
        (Backend::Gpu, "gpu", "WGSL compute shaders through wgpu"),
    ];
}

/// The vector environment `backend` asks for, at the start of episode 0.
pub fn make_env(s: &Scenario, factories: usize, backend: Backend) -> anyhow::Result<Box<dyn VecEnv + Send>> {
    anyhow::ensure!(factories >= 1, "factories must be at least 1");
    match backend {
        Backend::Cpu => Ok(Box::new(CpuVecEnv::new(s, factories)?)),
        Backend::Gpu => Ok(Box::new(GpuVecEnv::with_context(gpu_context()?, s, factories, Default::default())?)),
    }
}

/// The process's one GPU device, opened on first use and shared by every GPU environment
/// and by burn's wgpu backend.
pub fn gpu_context() -> anyhow::Result<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    CTX.get_or_init(|| GpuContext::new().map_err(|e| format!("{e:#}"))).clone().map_err(|e| anyhow::anyhow!(e))
}

/// Who drives the lifters: chooses every lifter's action, each step.
pub trait Actor {
    /// The actions for step `t` of `env`, for every lifter of every factory.
    fn act(&mut self, env: &mut dyn VecEnv, t: u32) -> anyhow::Result<Actions<'_>>;
    /// Called after each step (a recurrent policy forgets where an episode ended).
    fn stepped(&mut self, _env: &mut dyn VecEnv) -> anyhow::Result<()> {
        Ok(())
    }
}

/// Discrete moves, as the scenario takes them: unchanged, or the same displacement at full
/// speed as a continuous action.
pub fn as_scenario_actions<'a>(s: &Scenario, moves: &'a [u32], continuous: &'a mut Vec<f32>) -> Actions<'a> {
    if s.params.continuous == 0 {
        return Actions::Discrete(moves);
    }
    continuous.clear();
    continuous.extend(moves.iter().flat_map(|&a| move_as_velocity(a)));
    Actions::Continuous(continuous)
}

pub use crate::sim::rules::propose_moves::move_as_velocity;

/// Uniformly random moves from the counter RNG: a function of (seed, factory, step,
/// lifter), so both paths and every rerun see the same ones.
#[derive(Default)]
pub struct RandomActor {
    moves: Vec<u32>,
    continuous: Vec<f32>,
}

impl Actor for RandomActor {
    fn act(&mut self, env: &mut dyn VecEnv, t: u32) -> anyhow::Result<Actions<'_>> {
        let s = env.scenario();
        self.moves.resize(env.factories() * s.lifters(), 0);
        random_actions(s, env.factories(), t, &mut self.moves);
        Ok(as_scenario_actions(s, &self.moves, &mut self.continuous))
    }
}

/// The scripted demonstrator, reading the full state.
pub struct DemonstratorActor {
    scenario: Scenario,
    demo: Demonstrator,
    moves: Vec<u32>,
    continuous: Vec<f32>,
}

impl DemonstratorActor {
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let moves = vec![0; factories * s.lifters()];
        DemonstratorActor { scenario: s.clone(), demo: Demonstrator::new(s, factories), moves, continuous: vec![] }
    }
}

impl Actor for DemonstratorActor {
    fn act(&mut self, env: &mut dyn VecEnv, _t: u32) -> anyhow::Result<Actions<'_>> {
        self.demo.act(&self.scenario, env.world()?, &mut self.moves);
        Ok(as_scenario_actions(&self.scenario, &self.moves, &mut self.continuous))
    }
}

/// The built-in actors, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScriptedPolicy {
    /// Uniformly random moves from the counter RNG.
    Random,
    /// The scripted demonstrator: grid path planning, local avoidance, owned bricks only.
    Demonstrator,
}

impl ScriptedPolicy {
    pub fn actor(self, s: &Scenario, factories: usize) -> Box<dyn Actor> {
        match self {
            ScriptedPolicy::Random => Box::new(RandomActor::default()),
            ScriptedPolicy::Demonstrator => Box::new(DemonstratorActor::new(s, factories)),
        }
    }
}

/// What one decision of a rollout hands its observer: the decision's index, the
/// environment after it, and the actions it held.
pub struct Step<'a> {
    pub t: u32,
    pub env: &'a mut dyn VecEnv,
    pub actions: Actions<'a>,
}

/// The decisions that make `steps` simulated steps of `s`, or an error naming `flag`
/// when `steps` is not a whole number of decisions.
pub fn decisions_in(s: &Scenario, steps: u32, flag: &str) -> anyhow::Result<u32> {
    let period = s.params.decision_period;
    anyhow::ensure!(
        steps.is_multiple_of(period),
        "{flag} {steps} is not a whole number of decisions: scenario `{}` decides every {period} steps",
        s.config.name
    );
    Ok(steps / period)
}

/// Runs `decisions` decisions of `env` under `actor`, calling `each` after every one.
/// Returns the simulated agent-steps per second of the stepping alone (the actor's time
/// excluded); a decision is `decision_period` steps.
pub fn rollout(
    env: &mut dyn VecEnv,
    actor: &mut dyn Actor,
    decisions: u32,
    mut each: impl FnMut(Step<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<f64> {
    let agent_steps = (env.factories() * env.lifters()) as f64 * env.scenario().params.decision_period as f64;
    let mut busy = 0.0f64;
    for t in 0..decisions {
        let actions = actor.act(env, t)?;
        let start = Instant::now();
        env.step(actions)?;
        busy += start.elapsed().as_secs_f64();
        each(Step { t, env, actions })?;
        actor.stepped(env)?;
    }
    Ok(decisions as f64 * agent_steps / busy.max(1e-9))
}

/// A progress bar on stderr for `len` units of work (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {per_sec} eta {eta}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}
