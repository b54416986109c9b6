//! `lifters simulate`: step factories under the random or the scripted policy.

use super::{Backend, PolicyKind};
use crate::demonstrator::Demonstrator;
use crate::scenario;
use crate::vecenv::{Actions, CpuVecEnv, Summary, VecEnv, random_actions};
use serde::Serialize;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub run: super::RunArgs,
    /// Factories stepped together.
    #[arg(long, default_value_t = 1)]
    pub factories: usize,
    /// Steps of 0.1 s; 3000 is the paper's "first five minutes".
    #[arg(long, default_value_t = 3000)]
    pub steps: u32,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// What `simulate --json` prints. Every field but `agent_steps_per_s` is a function of
/// the arguments alone.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct SimulateReport {
    pub scenario: String,
    pub policy: String,
    pub backend: String,
    pub factories: usize,
    pub lifters: usize,
    pub steps: u32,
    pub seed: u32,
    #[serde(flatten)]
    pub summary: Summary,
    pub bricks_per_lifter: f64,
    pub agent_steps_per_s: f64,
}

/// Builds the vector environment the backend asks for.
pub fn make_env(s: &scenario::Scenario, factories: usize, backend: Backend) -> anyhow::Result<Box<dyn VecEnv>> {
    anyhow::ensure!(factories >= 1, "--factories must be at least 1");
    match backend {
        Backend::Cpu => Ok(Box::new(CpuVecEnv::new(s, factories)?)),
        Backend::Gpu => Ok(Box::new(crate::gpu::GpuVecEnv::with_context(gpu_context()?, s, factories, Default::default())?)),
    }
}

/// The process's one GPU device, opened on first use (bench builds many environments).
pub fn gpu_context() -> anyhow::Result<std::sync::Arc<crate::gpu::GpuContext>> {
    static CTX: std::sync::OnceLock<Result<std::sync::Arc<crate::gpu::GpuContext>, String>> = std::sync::OnceLock::new();
    CTX.get_or_init(|| crate::gpu::GpuContext::new().map_err(|e| format!("{e:#}"))).clone().map_err(|e| anyhow::anyhow!(e))
}

/// Runs `steps` steps, calling `each` after every step with the env. Returns the
/// agent-steps per second of the stepping alone (policy time excluded for the random
/// policy, included for the demonstrator).
pub fn rollout(
    env: &mut dyn VecEnv,
    policy: PolicyKind,
    steps: u32,
    mut each: impl FnMut(u32, &mut dyn VecEnv) -> anyhow::Result<()>,
) -> anyhow::Result<f64> {
    let s = env.scenario().clone();
    let f = env.factories();
    let mut actions = vec![0u32; f * s.lifters()];
    let mut demo = (policy == PolicyKind::Demonstrator).then(|| Demonstrator::new(&s, f));
    let mut busy = 0.0f64;
    for t in 0..steps {
        match demo.as_mut() {
            Some(d) => d.act(&s, env.world()?, &mut actions),
            None => random_actions(&s, f, t, &mut actions),
        }
        let start = Instant::now();
        env.step(Actions::Discrete(&actions))?;
        busy += start.elapsed().as_secs_f64();
        each(t, env)?;
    }
    Ok((steps as f64 * (f * s.lifters()) as f64) / busy.max(1e-9))
}

pub fn simulate(a: &SimulateArgs, show_progress: bool) -> anyhow::Result<SimulateReport> {
    let run = &a.run;
    let s = scenario::load(&run.scenario, run.seed)?;
    let mut env = make_env(&s, a.factories, run.backend)?;
    let bar = show_progress.then(|| super::progress(a.steps as u64, "simulating"));
    let rate = rollout(env.as_mut(), run.policy, a.steps, |t, _| {
        if let Some(b) = &bar {
            if t % 50 == 0 {
                b.set_position(t as u64);
            }
        }
        Ok(())
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let summary = Summary::of(&s, env.world()?);
    let lifters = s.lifters();
    Ok(SimulateReport {
        scenario: run.scenario.clone(),
        policy: format!("{:?}", run.policy).to_lowercase(),
        backend: format!("{:?}", run.backend).to_lowercase(),
        factories: a.factories,
        lifters,
        steps: a.steps,
        seed: run.seed,
        bricks_per_lifter: summary.bricks_delivered as f64 / (a.factories * lifters) as f64,
        summary,
        agent_steps_per_s: rate,
    })
}

pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let r = simulate(&a, !a.json)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let c = &r.summary.collisions;
    println!("scenario {} · {} policy · {} factories × {} lifters · {} steps · seed {}", r.scenario, r.policy, r.factories, r.lifters, r.steps, r.seed);
    println!("bricks delivered      {:>10}  ({:.1} per lifter)", r.summary.bricks_delivered, r.bricks_per_lifter);
    println!("picks                 {:>10}", r.summary.picks);
    println!("collections completed {:>10}", r.summary.collections_completed);
    println!("bricks on floor       {:>10}", r.summary.bricks_on_floor);
    println!("bricks carried        {:>10}", r.summary.bricks_carried);
    println!("collisions            wall {} · lifter {} · human {} · truck {} · obstacle {} · machine {}", c.wall, c.lifter, c.human, c.truck, c.obstacle, c.machine);
    println!("mean reward / lifter  {:>10.3}", r.summary.mean_reward_per_lifter);
    println!("agent-steps / s       {:>10.0}", r.agent_steps_per_s);
    Ok(())
}
