//! `lifters eval`: a policy for the paper's first five minutes (3000 steps) on one
//! factory per seed — bricks delivered, collisions and mean reward per seed, then the
//! mean and spread (sample standard deviation) over seeds. The trained policy, the
//! demonstrator and the random policy go through the same harness.

use super::policy::{Mode, Policy};
use super::rand::Rng;
use crate::cli::Backend;
use crate::demonstrator::Demonstrator;
use crate::scenario::Scenario;
use crate::vecenv::{Actions, Summary, random_actions};
use serde::Serialize;

/// Who acts.
pub enum Actor<'a> {
    Trained(&'a Policy, Mode),
    Demonstrator,
    Random,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SeedResult {
    pub seed: u32,
    pub bricks_delivered: u64,
    pub collisions: u64,
    pub mean_reward: f64,
}

#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct MeanSpread {
    pub mean: f64,
    pub spread: f64,
}

fn mean_spread(v: &[f64]) -> MeanSpread {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let spread = if v.len() > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    MeanSpread { mean, spread }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EvalReport {
    pub scenario: String,
    pub policy: String,
    pub steps: u32,
    pub lifters: usize,
    pub seeds: Vec<SeedResult>,
    pub bricks_delivered: MeanSpread,
    pub collisions: MeanSpread,
    pub mean_reward: MeanSpread,
}

/// Runs `actor` for `steps` steps on seeds `first_seed..first_seed + seeds`.
pub fn evaluate(s: &Scenario, actor: &Actor, name: &str, seeds: u32, first_seed: u32, steps: u32, backend: Backend, mut progress: impl FnMut()) -> anyhow::Result<EvalReport> {
    anyhow::ensure!(seeds >= 1, "--seeds must be at least 1");
    let n = s.lifters();
    let mut results = vec![];
    for seed in first_seed..first_seed + seeds {
        let sc = s.with_seed(seed);
        let mut env = crate::cli::simulate::make_env(&sc, 1, backend)?;
        let mut rng = Rng::new(seed as u64 ^ 0xe7a1);
        let mut demo = matches!(actor, Actor::Demonstrator).then(|| Demonstrator::new(&sc, 1));
        let mut mem = match actor {
            Actor::Trained(p, _) => p.model.zero_memory(n, &p.device),
            _ => None,
        };
        let mut actions = vec![0u32; n];
        for t in 0..steps {
            match actor {
                Actor::Trained(p, mode) => {
                    let (d, next) = p.act(env.observations()?, mem.as_ref(), &mut rng, *mode, false)?;
                    if p.config.continuous {
                        env.step(Actions::Continuous(&d.actions_continuous))?;
                    } else {
                        env.step(Actions::Discrete(&d.actions))?;
                    }
                    let ended = env.dones()?[0] != 0;
                    mem = next.map(|m| p.reset_memory(m, &vec![ended; n]));
                }
                Actor::Demonstrator => {
                    demo.as_mut().expect("demonstrator").act(&sc, env.world()?, &mut actions);
                    step_discrete(env.as_mut(), &sc, &actions)?;
                }
                Actor::Random => {
                    random_actions(&sc, 1, t, &mut actions);
                    step_discrete(env.as_mut(), &sc, &actions)?;
                }
            }
        }
        let sum = Summary::of(&sc, env.world()?);
        let c = sum.collisions;
        results.push(SeedResult {
            seed,
            bricks_delivered: sum.bricks_delivered,
            collisions: c.wall + c.lifter + c.human + c.truck + c.obstacle + c.machine,
            mean_reward: sum.mean_reward_per_lifter,
        });
        progress();
    }
    let col = |f: fn(&SeedResult) -> f64| mean_spread(&results.iter().map(f).collect::<Vec<_>>());
    Ok(EvalReport {
        scenario: s.config.name.clone(),
        policy: name.to_string(),
        steps,
        lifters: n,
        bricks_delivered: col(|r| r.bricks_delivered as f64),
        collisions: col(|r| r.collisions as f64),
        mean_reward: col(|r| r.mean_reward),
        seeds: results,
    })
}

/// Discrete actions, converted for a continuous-action scenario.
fn step_discrete(env: &mut dyn crate::vecenv::VecEnv, s: &Scenario, actions: &[u32]) -> anyhow::Result<()> {
    if s.params.continuous != 0 {
        let c: Vec<f32> = actions.iter().flat_map(|&a| super::demos::discrete_to_continuous(a)).collect();
        env.step(Actions::Continuous(&c))
    } else {
        env.step(Actions::Discrete(actions))
    }
}
