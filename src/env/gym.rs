//! The Gymnasium view of a vector environment, which the Python API wraps: one sub-env
//! per lifter, factory-major; episodes that end only by time-out (truncation, never
//! termination); Gymnasium 1.x's two auto-reset modes; the return and length of each
//! finished episode; and each decision's events per lifter.
//!
//! The simulator resets a finished factory inside the step that ends it, so its
//! observations are already the new episode's. The observation before that reset, which
//! both modes need, is computed by a look-ahead: the factory is copied before the step
//! and the copy stepped with the same actions under a scenario whose episodes never end,
//! which changes nothing else (no rule reads the episode length but the clock's).

use crate::sim::layout::EventTotals;
use crate::sim::scenario::{self, Scenario};
use crate::sim::state::{Field, World};
use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv};

/// When a finished sub-env starts its next episode (Gymnasium's `AutoresetMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoReset {
    /// The step that ends an episode returns its last observation; the next step
    /// returns the new episode's first, ignoring that step's actions, with reward 0.
    NextStep,
    /// The step that ends an episode returns the new episode's first observation and
    /// puts the last one in `final_obs`.
    SameStep,
}

impl std::str::FromStr for AutoReset {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Self> {
        match s {
            "next_step" => Ok(AutoReset::NextStep),
            "same_step" => Ok(AutoReset::SameStep),
            _ => anyhow::bail!("autoreset must be \"next_step\" or \"same_step\", not {s:?}"),
        }
    }
}

/// A vector environment with Gymnasium's step outputs. Every per-agent vector is
/// factory-major, `factories × lifters` long; they hold the last step's values.
pub struct GymVecEnv {
    env: Box<dyn VecEnv + Send>,
    /// The built-in name or TOML path the scenario came from, so `reset(seed)` can load
    /// it with another seed as the command line's `--seed` would.
    source: String,
    mode: AutoReset,
    pub rewards: Vec<f32>,
    pub truncated: Vec<bool>,
    /// Per factory: its episode ended with the last step.
    pub ended: Vec<bool>,
    /// `obs_len` floats per agent: the last observation of an episode that ended with
    /// the last step (zeros for the other agents).
    pub final_obs: Vec<f32>,
    /// Per agent: the return and the length in decisions of the episode that ended with
    /// the last step (zero for the others).
    pub episode_return: Vec<f32>,
    pub episode_length: Vec<u32>,
    /// Per agent: what happened during the last decision (picks, drops, collisions by
    /// kind), summed over its steps.
    pub events: Vec<EventTotals>,
    running_return: Vec<f64>,
    running_length: Vec<u32>,
    last_totals: Vec<EventTotals>,
    /// The factories whose rows of `final_obs` the last step wrote.
    written: Vec<usize>,
    /// `NextStep` only: per factory that has just ended, its new episode's first state,
    /// put back after the step that returns it.
    held: Vec<Option<World>>,
}

impl GymVecEnv {
    /// `factories` copies of the scenario `source` (a built-in name or a TOML path).
    pub fn new(mut env: Box<dyn VecEnv + Send>, source: &str, mode: AutoReset) -> anyhow::Result<Self> {
        let (f, agents) = (env.factories(), env.factories() * env.lifters());
        let obs_len = env.scenario().obs_len();
        if mode == AutoReset::NextStep {
            anyhow::ensure!(
                env.as_any().is::<CpuVecEnv>(),
                "autoreset=\"next_step\" needs the CPU backend: the GPU path resets a factory within the step that ends it (use autoreset=\"same_step\")"
            );
        }
        let mut g = GymVecEnv {
            env,
            source: source.to_string(),
            mode,
            rewards: vec![0.0; agents],
            truncated: vec![false; agents],
            ended: vec![false; f],
            final_obs: vec![0.0; agents * obs_len],
            episode_return: vec![0.0; agents],
            episode_length: vec![0; agents],
            events: vec![EventTotals::default(); agents],
            running_return: vec![0.0; agents],
            running_length: vec![0; agents],
            last_totals: vec![],
            written: vec![],
            held: vec![None; f],
        };
        g.clear()?;
        Ok(g)
    }

    pub fn env(&mut self) -> &mut dyn VecEnv {
        self.env.as_mut()
    }

    pub fn scenario(&self) -> &Scenario {
        self.env.scenario()
    }

    /// Every factory at the start of episode 0; with a seed, of the scenario loaded with
    /// that seed (which must have the same sizes: a random-N layout may not).
    pub fn reset(&mut self, seed: Option<u32>) -> anyhow::Result<()> {
        match seed {
            Some(seed) => {
                let next = scenario::load(&self.source, seed)?;
                self.env.restart(&next)?;
            }
            None => self.env.reset()?,
        }
        self.clear()
    }

    fn clear(&mut self) -> anyhow::Result<()> {
        self.rewards.fill(0.0);
        self.truncated.fill(false);
        self.ended.fill(false);
        self.final_obs.fill(0.0);
        self.episode_return.fill(0.0);
        self.episode_length.fill(0);
        self.events.fill(EventTotals::default());
        self.running_return.fill(0.0);
        self.running_length.fill(0);
        self.held.fill(None);
        self.last_totals = self.env.fields(&[Field::Totals])?.totals.clone();
        // The GPU path reads its observations back here, so that the host buffer the
        // Python views alias holds them.
        self.env.observations()?;
        Ok(())
    }

    /// One decision for every agent.
    pub fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<()> {
        let (lifters, obs_len) = (self.env.lifters(), self.env.scenario().obs_len());
        let (period, max_steps) = (self.env.scenario().params.decision_period, self.env.scenario().params.max_steps);
        let clock = &self.env.fields(&[Field::Clock])?.clock;
        let ending: Vec<usize> =
            (0..clock.len()).filter(|&f| self.held[f].is_none() && clock[f].step + period >= max_steps).collect();
        let before: Vec<(usize, World)> = if ending.is_empty() {
            vec![]
        } else {
            let w = self.env.world()?;
            ending.iter().map(|&f| (f, w.one(f))).collect()
        };
        self.env.step(actions)?;
        let per_factory = lifters * obs_len;
        for f in std::mem::take(&mut self.written) {
            self.final_obs[f * per_factory..(f + 1) * per_factory].fill(0.0);
        }
        if !before.is_empty() {
            let mut endless = self.env.scenario().clone();
            endless.params.max_steps = u32::MAX;
            for (f, one) in before {
                let mut lookahead = CpuVecEnv::from_world(&endless, one)?;
                lookahead.step(factory_actions(actions, f, lifters))?;
                self.final_obs[f * per_factory..(f + 1) * per_factory].copy_from_slice(lookahead.observations()?);
                self.written.push(f);
            }
        }
        self.rewards.copy_from_slice(self.env.rewards()?);
        let dones = self.env.dones()?;
        let held: Vec<usize> = (0..dones.len()).filter(|&f| self.held[f].is_some()).collect();
        if !held.is_empty() {
            let w = cpu(self.env.as_mut()).world_mut();
            for &f in &held {
                w.put_one(f, &self.held[f].take().expect("held"));
            }
        }
        let totals = &self.env.fields(&[Field::Totals])?.totals;
        for (a, (now, last)) in totals.iter().zip(&mut self.last_totals).enumerate() {
            self.events[a] = delta(now, last);
            *last = *now;
        }
        for (f, &done) in dones.iter().enumerate() {
            let agents = f * lifters..(f + 1) * lifters;
            let on_hold = held.contains(&f);
            self.ended[f] = done != 0 && !on_hold;
            for a in agents.clone() {
                if on_hold {
                    self.rewards[a] = 0.0;
                } else {
                    self.running_return[a] += self.rewards[a] as f64;
                    self.running_length[a] += 1;
                }
                self.truncated[a] = self.ended[f];
                let (r, l) = if self.ended[f] {
                    (std::mem::take(&mut self.running_return[a]) as f32, std::mem::take(&mut self.running_length[a]))
                } else {
                    (0.0, 0)
                };
                self.episode_return[a] = r;
                self.episode_length[a] = l;
            }
            if self.ended[f] && self.mode == AutoReset::NextStep {
                let w = cpu(self.env.as_mut()).world_mut();
                self.held[f] = Some(w.one(f));
                let span = agents.start * obs_len..agents.end * obs_len;
                w.obs[span.clone()].copy_from_slice(&self.final_obs[span]);
            }
        }
        self.env.observations()?;
        Ok(())
    }
}

fn cpu(env: &mut dyn VecEnv) -> &mut CpuVecEnv {
    env.as_any().downcast_mut::<CpuVecEnv>().expect("next_step mode is checked to run on the CPU path")
}

/// Factory `f`'s part of a step's actions.
fn factory_actions(actions: Actions<'_>, f: usize, lifters: usize) -> Actions<'_> {
    match actions {
        Actions::Discrete(a) => Actions::Discrete(&a[f * lifters..(f + 1) * lifters]),
        Actions::Continuous(a) => Actions::Continuous(&a[2 * f * lifters..2 * (f + 1) * lifters]),
    }
}

fn delta(now: &EventTotals, last: &EventTotals) -> EventTotals {
    const WORDS: usize = size_of::<EventTotals>() / 4;
    let (now, last): (&[u32; WORDS], &[u32; WORDS]) = (bytemuck::cast_ref(now), bytemuck::cast_ref(last));
    bytemuck::cast(std::array::from_fn::<u32, WORDS, _>(|i| now[i].wrapping_sub(last[i])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::ScenarioConfig;
    use crate::sim::vecenv::random_actions;

    const FACTORIES: usize = 3;

    /// paper-1 with episodes of 10 decisions, so a few steps cross several ends.
    fn short(max_steps: u32) -> Scenario {
        let mut cfg = ScenarioConfig::builtin("paper-1", 4).unwrap().unwrap();
        cfg.max_steps = max_steps;
        Scenario::compile(cfg, 4).unwrap()
    }

    fn gym(s: &Scenario, mode: AutoReset) -> GymVecEnv {
        GymVecEnv::new(Box::new(CpuVecEnv::new(s, FACTORIES).unwrap()), "paper-1", mode).unwrap()
    }

    fn moves(s: &Scenario, t: u32) -> Vec<u32> {
        let mut a = vec![0; FACTORIES * s.lifters()];
        random_actions(s, FACTORIES, t, &mut a);
        a
    }

    /// The last observation of an episode is what a twin whose episodes never end
    /// observes after the same actions; same_step returns the new episode's first one
    /// beside it, next_step returns it and then the new episode's first, at reward 0,
    /// and from there runs one decision behind same_step.
    #[test]
    fn both_modes_return_the_last_observation_before_the_reset() {
        let s = short(50);
        let decisions = 10;
        let mut endless_s = s.clone();
        endless_s.params.max_steps = u32::MAX;
        let mut endless = CpuVecEnv::new(&endless_s, FACTORIES).unwrap();
        let (mut same, mut next) = (gym(&s, AutoReset::SameStep), gym(&s, AutoReset::NextStep));
        let mut returns = [0.0f64; FACTORIES];
        for t in 0..decisions {
            let a = moves(&s, t);
            for env in [&mut same, &mut next] {
                env.step(Actions::Discrete(&a)).unwrap();
            }
            endless.step(Actions::Discrete(&a)).unwrap();
            let last = t + 1 == decisions;
            assert!(same.truncated.iter().chain(&next.truncated).all(|&x| x == last), "decision {t}: truncated");
            assert_eq!(same.rewards, next.rewards, "decision {t}: rewards");
            returns[0] += same.rewards[0] as f64;
        }
        let final_obs = endless.observations().unwrap().to_vec();
        assert_eq!(same.final_obs, final_obs, "same_step: final_obs");
        assert_eq!(next.env().observations().unwrap(), &final_obs[..], "next_step: the observation of the last step");
        assert_ne!(same.env().observations().unwrap(), &final_obs[..], "same_step returns the new episode's first");
        assert_eq!(same.episode_length, vec![decisions; FACTORIES], "episode lengths in decisions");
        assert!((same.episode_return[0] as f64 - returns[0]).abs() < 1e-4, "the episode's return");
        let first = same.env().observations().unwrap().to_vec();
        next.step(Actions::Discrete(&moves(&s, 99))).unwrap();
        assert_eq!(next.env().observations().unwrap(), &first[..], "next_step: the new episode's first observation");
        assert!(next.rewards.iter().all(|&r| r == 0.0) && next.truncated.iter().all(|&x| !x), "the reset step");
        for t in 0..4 {
            let a = moves(&s, 200 + t);
            same.step(Actions::Discrete(&a)).unwrap();
            next.step(Actions::Discrete(&a)).unwrap();
            assert_eq!(same.env().observations().unwrap(), next.env().observations().unwrap(), "decision {t} after");
            assert_eq!(same.rewards, next.rewards, "decision {t} after: rewards");
        }
    }

    /// The per-decision events add up to the simulator's running totals, and reset()
    /// with a seed is the environment that seed makes.
    #[test]
    fn events_add_up_and_reset_with_a_seed_is_that_seed() {
        let s = short(5000);
        let mut g = gym(&s, AutoReset::SameStep);
        let mut picks = 0u64;
        for t in 0..150 {
            g.step(Actions::Discrete(&moves(&s, t))).unwrap();
            picks += g.events.iter().map(|e| e.picks as u64).sum::<u64>();
        }
        let totals: u64 = g.env().world().unwrap().totals.iter().map(|x| x.picks as u64).sum();
        assert!(picks > 0 && picks == totals, "{picks} picks counted against {totals}");
        g.reset(Some(9)).unwrap();
        let fresh = CpuVecEnv::new(&scenario::load("paper-1", 9).unwrap(), FACTORIES).unwrap();
        assert_eq!(g.env().world().unwrap().human_pos, fresh.world_ref().human_pos, "reset(seed=9)");
        assert_eq!(g.env().observations().unwrap(), fresh.world_ref().obs.as_slice(), "reset(seed=9)");
    }
}
