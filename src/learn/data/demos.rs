//! Demonstrations: the scripted demonstrator's observations and actions, recorded to the
//! versioned, checksummed binary format of `docs/demos.md`.
//!
//! The demonstrator reads the full state, but only what the policy observes is recorded,
//! so imitation (BC, GAIL) learns from the same inputs the policy gets.

use super::binfile::{Reader, Writer, write_atomic};
use crate::demonstrator::Demonstrator;
use crate::env::{Actor, as_scenario_actions, rollout};
use crate::sim::consts::STREAM_DEMO_NOISE;
use crate::sim::rng::{RngKey, draw, probability_threshold};
use crate::sim::rules::propose_moves::move_as_velocity;
use crate::sim::scenario::Scenario;
use crate::sim::vecenv::{Actions, CpuVecEnv, Summary, VecEnv};

/// The demonstrator, recording its moves per lifter, with a random move executed instead
/// at a rate of `noise` (see [`Demos::record`]).
struct Recorder {
    scenario: Scenario,
    demo: Demonstrator,
    threshold: u32,
    moves: Vec<u32>,
    executed: Vec<u32>,
    continuous: Vec<f32>,
    /// Per lifter: the demonstrator's moves, and what was executed.
    labels: Vec<Vec<u32>>,
    executed_log: Vec<Vec<u32>>,
}

impl Recorder {
    fn new(s: &Scenario, factories: usize, noise: f64, steps: usize) -> Self {
        let n = factories * s.lifters();
        Recorder {
            scenario: s.clone(),
            demo: Demonstrator::new(s, factories),
            threshold: probability_threshold(noise),
            moves: vec![0; n],
            executed: vec![0; n],
            continuous: vec![],
            labels: vec![Vec::with_capacity(steps); n],
            executed_log: vec![Vec::with_capacity(steps); n],
        }
    }
}

impl Actor for Recorder {
    fn act(&mut self, env: &mut dyn VecEnv, t: u32) -> anyhow::Result<Actions<'_>> {
        let s = &self.scenario;
        self.demo.act(s, env.world()?, &mut self.moves);
        let n = s.lifters();
        let choices = 4 + s.params.stay_action;
        for (a, (&m, out)) in self.moves.iter().zip(self.executed.iter_mut()).enumerate() {
            let key = |item: u32| RngKey {
                seed: s.params.seed,
                factory: (a / n) as u32,
                episode: 0,
                step: t,
                stream: STREAM_DEMO_NOISE,
                item: 2 * (a % n) as u32 + item,
            };
            *out = if self.threshold != 0 && draw(key(0)) < self.threshold { draw(key(1)) % choices } else { m };
            self.labels[a].push(m);
            self.executed_log[a].push(*out);
        }
        Ok(as_scenario_actions(s, &self.executed, &mut self.continuous))
    }
}
use anyhow::Context;
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"LFTRDEMO";
pub const VERSION: u32 = 2;

/// Recorded episodes. Samples are ordered episode, then lifter, then step, so every
/// lifter's trajectory is contiguous.
#[derive(Clone, Debug, PartialEq)]
pub struct Demos {
    pub scenario: String,
    pub obs_len: usize,
    pub continuous: bool,
    /// Discrete: number of actions; continuous: action dimensions.
    pub action_dim: usize,
    pub lifters: usize,
    pub episodes: usize,
    /// Decisions (samples per lifter) per episode: `max_steps / decision_period`.
    pub steps: usize,
    /// Simulated steps each recorded action was held for.
    pub decision_period: u32,
    pub seed: u32,
    /// The probability that a random move was executed in place of the recorded one.
    pub noise: f32,
    /// Bricks the demonstrator delivered over all recorded episodes.
    pub bricks_delivered: u64,
    pub obs: Vec<f32>,
    /// Discrete action indices (empty for continuous demos).
    pub actions: Vec<u32>,
    /// Continuous actions, `action_dim` per sample (empty for discrete demos).
    pub actions_continuous: Vec<f32>,
}

impl Demos {
    pub fn samples(&self) -> usize {
        self.episodes * self.lifters * self.steps
    }

    /// Runs the demonstrator for `episodes` whole episodes of `s` (on up to 16 factories at
    /// once), calling `progress` with the decisions done. With `noise` p > 0, each lifter
    /// executes a random move instead of the demonstrator's with probability p at every
    /// decision, while the demonstrator's move is what is recorded: the demonstrations
    /// then hold states off its path, and how it gets back.
    pub fn record(s: &Scenario, episodes: usize, noise: f64, progress: impl FnMut(u64)) -> anyhow::Result<Demos> {
        Ok(Self::recording(s, episodes, noise, progress)?.0)
    }

    /// [`Demos::record`], and the moves executed at each sample (the recorded ones where no
    /// noise struck), so that a check can replay the episodes.
    pub fn recording(
        s: &Scenario,
        episodes: usize,
        noise: f64,
        mut progress: impl FnMut(u64),
    ) -> anyhow::Result<(Demos, Vec<u32>)> {
        anyhow::ensure!(episodes >= 1, "episodes must be at least 1");
        anyhow::ensure!((0.0..=1.0).contains(&noise), "noise {noise} is outside 0..=1");
        let continuous = s.params.continuous != 0;
        let n = s.lifters();
        let steps = (s.params.max_steps / s.params.decision_period) as usize;
        let obs_len = s.obs_len();
        let per_round = episodes.min(16);
        let mut demos = Demos {
            scenario: s.config.name.clone(),
            obs_len,
            continuous,
            action_dim: s.action_dim(),
            lifters: n,
            episodes,
            steps,
            decision_period: s.params.decision_period,
            seed: s.params.seed,
            noise: noise as f32,
            bricks_delivered: 0,
            obs: Vec::with_capacity(episodes * n * steps * obs_len),
            actions: vec![],
            actions_continuous: vec![],
        };
        let mut executed_all = Vec::with_capacity(episodes * n * steps);
        let mut done = 0usize;
        let mut round = 0u32;
        while done < episodes {
            // Each round its own seed, so that rounds are different episodes.
            let sr = s.with_seed(s.params.seed.wrapping_add(round.wrapping_mul(0x9e37_79b9)));
            let f = per_round.min(episodes - done);
            let mut env = CpuVecEnv::new(&sr, f)?;
            let mut actor = Recorder::new(&sr, f, noise, steps);
            // [factory][lifter] observations of this round; `seen` holds the observations
            // the decision's moves were chosen from.
            let mut obs = vec![Vec::with_capacity(steps * obs_len); f * n];
            let mut seen = env.observations()?.to_vec();
            rollout(&mut env, &mut actor, steps as u32, |step| {
                for (a, o) in obs.iter_mut().enumerate() {
                    o.extend_from_slice(&seen[a * obs_len..(a + 1) * obs_len]);
                }
                seen.copy_from_slice(step.env.observations()?);
                if step.t % 100 == 0 {
                    progress((round as u64 * steps as u64) + step.t as u64);
                }
                Ok(())
            })?;
            demos.bricks_delivered += Summary::of(&sr, env.world()?).bricks_delivered;
            for ((o, labels), executed) in obs.iter().zip(&actor.labels).zip(&actor.executed_log) {
                demos.obs.extend_from_slice(o);
                if continuous {
                    demos.actions_continuous.extend(labels.iter().flat_map(|&m| move_as_velocity(m)));
                } else {
                    demos.actions.extend_from_slice(labels);
                }
                executed_all.extend_from_slice(executed);
            }
            done += f;
            round += 1;
        }
        Ok((demos, executed_all))
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.bytes.extend_from_slice(MAGIC);
        w.u32(VERSION);
        w.blob(self.scenario.as_bytes());
        w.u32(self.obs_len as u32);
        w.u8(self.continuous as u8);
        w.u32(self.action_dim as u32);
        w.u32(self.lifters as u32);
        w.u32(self.episodes as u32);
        w.u32(self.steps as u32);
        w.u32(self.decision_period);
        w.u32(self.seed);
        w.f32s(&[self.noise]);
        w.u64(self.bricks_delivered);
        w.f32s(&self.obs);
        if self.continuous {
            w.f32s(&self.actions_continuous);
        } else {
            w.u32s(&self.actions);
        }
        w.finish()
    }

    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        write_atomic(path, &self.to_bytes())
    }

    pub fn from_bytes(bytes: &[u8], what: &str) -> anyhow::Result<Demos> {
        let mut r = Reader::new(bytes, what);
        let magic = r.take(8, "magic number")?;
        anyhow::ensure!(magic == MAGIC, "{what} is not a lifters demonstration file (wrong magic number)");
        let version = r.u32("version")?;
        anyhow::ensure!(
            version == VERSION,
            "{what} has demo format version {version}; this build reads version {VERSION}"
        );
        let scenario = String::from_utf8(r.blob("scenario name")?.to_vec())
            .map_err(|_| anyhow::anyhow!("{what} is corrupted: the scenario name is not UTF-8"))?;
        let obs_len = r.u32("observation length")? as usize;
        let kind = r.u8("action kind")?;
        anyhow::ensure!(
            kind <= 1,
            "{what} is corrupted: action kind {kind} is neither 0 (discrete) nor 1 (continuous)"
        );
        let continuous = kind == 1;
        let action_dim = r.u32("action size")? as usize;
        let lifters = r.u32("lifter count")? as usize;
        let episodes = r.u32("episode count")? as usize;
        let steps = r.u32("decisions per episode")? as usize;
        let decision_period = r.u32("decision period")?;
        let seed = r.u32("seed")?;
        let noise = r.f32s(1, "recording noise")?[0];
        let bricks_delivered = r.u64("bricks delivered")?;
        // BC and GAIL draw from these; a file with none of one would fail them later.
        anyhow::ensure!(
            episodes >= 1 && lifters >= 1 && steps >= 1,
            "{what} holds no samples ({episodes} episodes × {lifters} lifters × {steps} decisions)"
        );
        let samples = episodes.checked_mul(lifters).and_then(|x| x.checked_mul(steps));
        let samples = samples.ok_or_else(|| anyhow::anyhow!("{what} is corrupted: impossible sample count"))?;
        let floats = samples
            .checked_mul(obs_len)
            .ok_or_else(|| anyhow::anyhow!("{what} is corrupted: impossible sample count"))?;
        let obs = r.f32s(floats, "observations")?;
        let (actions, actions_continuous) = if continuous {
            (vec![], r.f32s(samples * action_dim, "actions")?)
        } else {
            (r.u32s(samples, "actions")?, vec![])
        };
        r.finish()?;
        if !continuous && let Some(i) = actions.iter().position(|&a| a as usize >= action_dim) {
            anyhow::bail!("{what} is corrupted: sample {i} has action {} of {action_dim}", actions[i]);
        }
        Ok(Demos {
            scenario,
            obs_len,
            continuous,
            action_dim,
            lifters,
            episodes,
            steps,
            decision_period,
            seed,
            noise,
            bricks_delivered,
            obs,
            actions,
            actions_continuous,
        })
    }

    pub fn load(path: &Path) -> anyhow::Result<Demos> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read demo file {}", path.display()))?;
        Demos::from_bytes(&bytes, &format!("demo file {}", path.display()))
    }

    /// Fails unless the policy of scenario `s` observes and acts exactly as recorded.
    pub fn check_matches(&self, s: &Scenario, what: &str) -> anyhow::Result<()> {
        let kind = |c: bool| if c { "continuous" } else { "discrete" };
        let continuous = s.params.continuous != 0;
        anyhow::ensure!(
            self.obs_len == s.obs_len(),
            "{what} does not match scenario `{}`: it was recorded on `{}` with {} observation floats, the scenario has {}",
            s.config.name,
            self.scenario,
            self.obs_len,
            s.obs_len()
        );
        anyhow::ensure!(
            self.decision_period == s.params.decision_period,
            "{what} does not match scenario `{}`: its actions were held for {} steps, the scenario decides every {}",
            s.config.name,
            self.decision_period,
            s.params.decision_period
        );
        anyhow::ensure!(
            self.continuous == continuous && self.action_dim == s.action_dim(),
            "{what} does not match scenario `{}`: it holds {} actions of size {}, the scenario takes {} actions of size {}",
            s.config.name,
            kind(self.continuous),
            self.action_dim,
            kind(continuous),
            s.action_dim()
        );
        Ok(())
    }

    /// The action of sample `i` as a policy-head row: one-hot or the continuous values.
    pub fn action_row(&self, i: usize, out: &mut [f32]) {
        if self.continuous {
            out.copy_from_slice(&self.actions_continuous[i * self.action_dim..(i + 1) * self.action_dim]);
        } else {
            out.fill(0.0);
            out[self.actions[i] as usize] = 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Demos {
        Demos {
            scenario: "one-bay".into(),
            obs_len: 3,
            continuous: false,
            action_dim: 4,
            lifters: 1,
            episodes: 2,
            steps: 2,
            decision_period: 5,
            seed: 5,
            noise: 0.0,
            bricks_delivered: 7,
            obs: (0..12).map(|x| x as f32).collect(),
            actions: vec![0, 1, 2, 3],
            actions_continuous: vec![],
        }
    }

    #[test]
    fn round_trip_and_each_kind_of_damage_is_named() {
        let d = tiny();
        let bytes = d.to_bytes();
        assert_eq!(Demos::from_bytes(&bytes, "f").unwrap(), d);
        let e = Demos::from_bytes(&bytes[..bytes.len() - 9], "f").unwrap_err().to_string();
        assert!(e.contains("truncated") && e.contains("actions"), "{e}");
        let mut bad = bytes.clone();
        let last_obs = bytes.len() - 4 - 16 - 1;
        bad[last_obs] ^= 0x40;
        let e = Demos::from_bytes(&bad, "f").unwrap_err().to_string();
        assert!(e.contains("corrupted") && e.contains("checksum"), "{e}");
        let mut wrong = bytes.clone();
        wrong[0] = b'X';
        assert!(Demos::from_bytes(&wrong, "f").unwrap_err().to_string().contains("magic"));
        let e = Demos::from_bytes(&[bytes.clone(), vec![0]].concat(), "f").unwrap_err().to_string();
        assert!(e.contains("corrupted"), "{e}");
    }

    #[test]
    fn a_mismatched_scenario_is_refused_naming_the_difference() {
        let s = crate::learn::train::testbed::one_bay(50);
        let mut d = tiny();
        let e = d.check_matches(&s, "demo file f").unwrap_err().to_string();
        assert!(e.contains("observation floats") && e.contains(&s.obs_len().to_string()), "{e}");
        d.obs_len = s.obs_len();
        d.action_dim = 5;
        let e = d.check_matches(&s, "demo file f").unwrap_err().to_string();
        assert!(e.contains("size 5"), "{e}");
        d.action_dim = 4;
        d.check_matches(&s, "demo file f").unwrap();
    }
}
