//! `lifters eval`: a policy for the paper's first five minutes (3000 steps) on one
//! factory per seed — bricks delivered, collisions and mean reward per seed, then the
//! mean and spread (sample standard deviation) over seeds. The trained policy, the
//! demonstrator and the random policy go through the same harness.

use super::policy::{Mode, Policy, PolicyActor};
use crate::env::{Actor, Backend, ScriptedPolicy, make_env, rollout};
use crate::sim::scenario::Scenario;
use crate::sim::vecenv::Summary;
use serde::{Deserialize, Serialize};

/// Who drives the lifters: a scripted policy or a trained one.
#[derive(Clone, Copy)]
pub enum ActorChoice<'a> {
    Scripted(ScriptedPolicy),
    Trained(&'a Policy, Mode),
}

impl<'a> ActorChoice<'a> {
    /// A fresh actor for `factories` factories of `s`; `seed` seeds a trained policy's
    /// action sampling.
    pub fn make(&self, s: &Scenario, factories: usize, seed: u32) -> Box<dyn Actor + 'a> {
        match *self {
            ActorChoice::Scripted(p) => p.actor(s, factories),
            ActorChoice::Trained(policy, mode) => {
                Box::new(PolicyActor::new(policy, mode, factories * s.lifters(), sampling_seed(seed)))
            }
        }
    }
}

/// The seed of a trained policy's action sampling for the run seed `seed` (its own
/// stream, apart from the simulator's); Python's `lifters.Policy` uses it too.
pub fn sampling_seed(seed: u32) -> u64 {
    seed as u64 ^ 0xe7a1
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SeedResult {
    pub seed: u32,
    pub bricks_delivered: u64,
    /// Collisions as events: contacts begun (0 in results written before they were
    /// counted).
    #[serde(default)]
    pub contacts: u64,
    /// Steps on which a move was blocked (what results before contacts called
    /// `collisions`).
    #[serde(alias = "collisions")]
    pub blocked_steps: u64,
    pub mean_reward: f64,
    /// Bricks still on the floor or carried at the end (not delivered in time).
    #[serde(default)]
    pub bricks_left: u64,
    /// Spawned − delivered − on the floor − carried − retired: 0 unless a brick vanished.
    #[serde(default)]
    pub bricks_lost: i64,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct MeanSpread {
    pub mean: f64,
    pub spread: f64,
}

/// The mean and the sample standard deviation (0 for one value).
pub fn mean_spread(v: &[f64]) -> MeanSpread {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let spread = if v.len() > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    MeanSpread { mean, spread }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EvalReport {
    pub scenario: String,
    pub policy: String,
    /// Simulated steps per seed, and the decisions they make.
    pub steps: u32,
    pub decisions: u32,
    pub lifters: usize,
    pub seeds: Vec<SeedResult>,
    pub bricks_delivered: MeanSpread,
    #[serde(default)]
    pub contacts: MeanSpread,
    #[serde(alias = "collisions")]
    pub blocked_steps: MeanSpread,
    pub mean_reward: MeanSpread,
    #[serde(default)]
    pub bricks_left: MeanSpread,
    /// Summed over the seeds.
    #[serde(default)]
    pub bricks_lost: i64,
}

/// Runs `actor` for `steps` simulated steps (a whole number of decisions) on seeds
/// `first_seed..first_seed + seeds`.
#[allow(clippy::too_many_arguments)] // the evaluation protocol's parameters, all plain
pub fn evaluate(
    s: &Scenario,
    actor: ActorChoice,
    name: &str,
    seeds: u32,
    first_seed: u32,
    steps: u32,
    backend: Backend,
    mut progress: impl FnMut(),
) -> anyhow::Result<EvalReport> {
    anyhow::ensure!(seeds >= 1, "seeds must be at least 1");
    let n = s.lifters();
    let decisions = crate::env::decisions_in(s, steps, "steps")?;
    let mut results = vec![];
    for seed in first_seed..first_seed + seeds {
        let sc = s.with_seed(seed);
        let mut env = make_env(&sc, 1, backend)?;
        rollout(env.as_mut(), actor.make(&sc, 1, seed).as_mut(), decisions, |_| Ok(()))?;
        let sum = Summary::of(&sc, env.world()?);
        results.push(SeedResult {
            seed,
            bricks_delivered: sum.bricks_delivered,
            contacts: sum.contacts.total(),
            blocked_steps: sum.blocked_steps.total(),
            bricks_left: sum.bricks_on_floor + sum.bricks_carried,
            bricks_lost: sum.bricks_lost(),
            mean_reward: sum.mean_reward_per_lifter,
        });
        progress();
    }
    let col = |f: fn(&SeedResult) -> f64| mean_spread(&results.iter().map(f).collect::<Vec<_>>());
    Ok(EvalReport {
        scenario: s.config.name.clone(),
        policy: name.to_string(),
        steps,
        decisions,
        lifters: n,
        bricks_delivered: col(|r| r.bricks_delivered as f64),
        contacts: col(|r| r.contacts as f64),
        blocked_steps: col(|r| r.blocked_steps as f64),
        mean_reward: col(|r| r.mean_reward),
        bricks_left: col(|r| r.bricks_left as f64),
        bricks_lost: results.iter().map(|r| r.bricks_lost).sum(),
        seeds: results,
    })
}
