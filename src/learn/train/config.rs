//! Trainer configuration in ML-Agents' YAML layout (`behaviors.<name>.…`).
//!
//! Every key ML-Agents would accept for what is implemented here is accepted with the
//! same meaning; anything else is refused with one line naming the key (serde's
//! `deny_unknown_fields`). Keys left out take ML-Agents' defaults, and the resolved file
//! (every key filled in) is written to the run directory, where it reads back unchanged.
//!
//! Step counts (`max_steps`, `summary_freq`, …) count agent steps, summed over all
//! lifters of all factories, and accept ML-Agents' float spelling (`5.0e6`).

use crate::learn::algo::ppo::PpoHyper;
use crate::learn::algo::sac::SacHyper;
use crate::learn::algo::schedule::Schedule;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A non-negative whole number written as an integer or as an integral float (`5.0e6`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct Count(pub u64);

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Count;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a non-negative whole number")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Count, E> {
                Ok(Count(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Count, E> {
                u64::try_from(v)
                    .map(Count)
                    .map_err(|_| E::custom(format!("{v} is negative; expected a non-negative whole number")))
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Count, E> {
                if v >= 0.0 && v.fract() == 0.0 && v < 1.8e19 {
                    Ok(Count(v as u64))
                } else {
                    Err(E::custom(format!("{v} is not a non-negative whole number")))
                }
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrainerType {
    Ppo,
    Sac,
}

/// `hyperparameters`: the union of PPO's and SAC's keys; [`BehaviorConfig::resolve`]
/// refuses the other trainer's keys.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hyperparameters {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub buffer_size: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_rate_schedule: Option<Schedule>,
    // PPO
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambd: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub num_epoch: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta_schedule: Option<Schedule>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon_schedule: Option<Schedule>,
    // SAC
    #[serde(skip_serializing_if = "Option::is_none")]
    pub buffer_init_steps: Option<Count>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_per_update: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_entcoef: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub save_replay_buffer: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reward_signal_steps_per_update: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemorySettings {
    #[serde(default = "default_memory_size")]
    pub memory_size: Count,
    #[serde(default = "default_sequence_length")]
    pub sequence_length: Count,
}
fn default_memory_size() -> Count {
    Count(128)
}
fn default_sequence_length() -> Count {
    Count(64)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkSettings {
    pub normalize: bool,
    pub hidden_units: Count,
    pub num_layers: Count,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub memory: Option<MemorySettings>,
    /// Not in ML-Agents' file (there an environment masks actions in its agent code): give
    /// the moves that `mask_moves` marks unsafe probability 0, in training and inference.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub mask_unsafe_moves: bool,
}
impl Default for NetworkSettings {
    fn default() -> Self {
        NetworkSettings {
            normalize: false,
            hidden_units: Count(128),
            num_layers: Count(2),
            memory: None,
            mask_unsafe_moves: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtrinsicSettings {
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    #[serde(default = "one")]
    pub strength: f64,
}
fn default_gamma() -> f64 {
    0.99
}
fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GailSettings {
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    #[serde(default = "one")]
    pub strength: f64,
    pub demo_path: String,
    #[serde(default)]
    pub use_actions: bool,
    #[serde(default = "default_gail_lr")]
    pub learning_rate: f64,
    /// Hidden units of the discriminator's two layers (ML-Agents: the signal's
    /// `network_settings.hidden_units`, 128; `encoding_size` is its deprecated name).
    #[serde(default = "default_encoding")]
    pub encoding_size: Count,
}
fn default_gail_lr() -> f64 {
    3e-4
}
fn default_encoding() -> Count {
    Count(128)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardSignals {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extrinsic: Option<ExtrinsicSettings>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gail: Option<GailSettings>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curiosity: Option<CuriositySettings>,
    /// Not in ML-Agents: potential-based shaping from the observed goal distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaping: Option<ShapingSettings>,
}
impl Default for RewardSignals {
    fn default() -> Self {
        RewardSignals {
            extrinsic: Some(ExtrinsicSettings { gamma: 0.99, strength: 1.0 }),
            gail: None,
            curiosity: None,
            shaping: None,
        }
    }
}

/// ML-Agents' curiosity signal (an intrinsic curiosity module): forward and inverse
/// models on a learned encoding; the reward is the forward model's surprise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CuriositySettings {
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    #[serde(default = "one")]
    pub strength: f64,
    /// Units of the encoder's layers (ML-Agents: the signal's `network_settings.hidden_units`).
    #[serde(default = "default_encoding")]
    pub encoding_size: Count,
    #[serde(default = "default_gail_lr")]
    pub learning_rate: f64,
}

/// Shaping from the goal distance (`src/learn/algo/shaping.rs`): F = γ·Φ(s′) − Φ(s) with
/// Φ(s) = −strength × the goal distance the lifter observes and γ the extrinsic signal's.
/// `gamma` is the discount of the shaping's own value head (SAC: Q stream), 0 by default
/// (unlike the other signals' 0.99): with the extrinsic γ a learned critic learns −Φ and
/// cancels the advantage the shaping would give, and on paper-1 PPO then delivered no
/// brick; with 0 each decision's advantage is its own progress toward the goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapingSettings {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    #[serde(default = "one")]
    pub strength: f64,
    /// F on the decisions that pick or deliver too, where the goal changes: strictly
    /// potential-based, so the optimal policy is exactly unchanged, but every pick and
    /// delivery then costs the distance to the next goal. Off: those decisions get no F.
    #[serde(default)]
    pub strict: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcSettings {
    pub demo_path: String,
    #[serde(default = "one")]
    pub strength: f64,
    /// Agent steps over which BC's learning rate anneals to 0 (0: constant).
    #[serde(default)]
    pub steps: Count,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<Count>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num_epoch: Option<Count>,
    /// Demo samples per BC update (0, ML-Agents' default: every demo sample).
    #[serde(default)]
    pub samples_per_update: Count,
    /// DAgger (not in ML-Agents): the first this many PPO updates also have the scripted
    /// demonstrator label the states their rollout visited, and the labelled samples join
    /// BC's (0: off).
    #[serde(default)]
    pub dagger_rounds: Count,
    /// At most this many labelled samples are kept, the oldest dropped first.
    #[serde(default = "default_dagger_samples")]
    pub dagger_samples: Count,
}
fn default_dagger_samples() -> Count {
    Count(500_000)
}

/// One behaviour, as written under `behaviors.<name>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BehaviorConfig {
    pub trainer_type: TrainerType,
    #[serde(default)]
    pub hyperparameters: Hyperparameters,
    #[serde(default)]
    pub network_settings: NetworkSettings,
    #[serde(default)]
    pub reward_signals: RewardSignals,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behavioral_cloning: Option<BcSettings>,
    #[serde(default = "default_max_steps")]
    pub max_steps: Count,
    #[serde(default = "default_time_horizon")]
    pub time_horizon: Count,
    #[serde(default = "default_summary_freq")]
    pub summary_freq: Count,
    #[serde(default = "default_checkpoint_interval")]
    pub checkpoint_interval: Count,
    #[serde(default = "default_keep_checkpoints")]
    pub keep_checkpoints: Count,
}
fn default_max_steps() -> Count {
    Count(500_000)
}
fn default_time_horizon() -> Count {
    Count(64)
}
fn default_summary_freq() -> Count {
    Count(50_000)
}
fn default_checkpoint_interval() -> Count {
    Count(500_000)
}
fn default_keep_checkpoints() -> Count {
    Count(5)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainerFile {
    pub behaviors: BTreeMap<String, BehaviorConfig>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Algorithm {
    Ppo(PpoHyper),
    Sac(SacHyper),
}

/// A behaviour with every default applied and every value checked.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainerConfig {
    pub behavior: String,
    /// The resolved file, as written to the run directory.
    pub file: BehaviorConfig,
    pub algorithm: Algorithm,
    pub hidden_units: usize,
    pub num_layers: usize,
    pub normalize: bool,
    pub memory_size: usize,
    pub sequence_length: usize,
    pub mask_unsafe_moves: bool,
    pub extrinsic: ExtrinsicSettings,
    pub gail: Option<GailSettings>,
    pub curiosity: Option<CuriositySettings>,
    /// Shaping with its γ resolved.
    pub shaping: Option<ShapingSettings>,
    pub bc: Option<BcSettings>,
    pub max_steps: u64,
    pub time_horizon: usize,
    pub summary_freq: u64,
    pub checkpoint_interval: u64,
    pub keep_checkpoints: usize,
}

impl TrainerConfig {
    /// Reads and resolves a YAML file; every error is one line naming the file and key.
    pub fn load(path: &Path) -> anyhow::Result<TrainerConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read trainer config {}: {e}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> anyhow::Result<TrainerConfig> {
        let file: TrainerFile = serde_yaml_ng::from_str(text)
            .map_err(|e| anyhow::anyhow!("trainer config {origin}: {}", e.to_string().replace('\n', " ")))?;
        anyhow::ensure!(
            file.behaviors.len() == 1,
            "trainer config {origin}: `behaviors` must hold exactly one behaviour (all lifters share one policy), found {}",
            file.behaviors.len()
        );
        let (name, b) = file.behaviors.into_iter().next().unwrap();
        b.resolve(&name).map_err(|e| anyhow::anyhow!("trainer config {origin}: behaviors.{name}.{e}"))
    }

    /// The resolved configuration as YAML (reads back to the same configuration).
    pub fn to_yaml(&self) -> anyhow::Result<String> {
        let file = TrainerFile { behaviors: BTreeMap::from([(self.behavior.clone(), self.file.clone())]) };
        Ok(serde_yaml_ng::to_string(&file)?)
    }

    pub fn ppo(&self) -> Option<&PpoHyper> {
        match &self.algorithm {
            Algorithm::Ppo(h) => Some(h),
            Algorithm::Sac(_) => None,
        }
    }
}

fn positive(key: &str, v: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(v.is_finite() && v > 0.0, "{key}: {v} must be a positive number");
    Ok(v)
}
fn unit(key: &str, v: f64) -> anyhow::Result<f64> {
    anyhow::ensure!((0.0..=1.0).contains(&v), "{key}: {v} must be within 0..=1");
    Ok(v)
}
fn at_least_one(key: &str, v: Count) -> anyhow::Result<usize> {
    anyhow::ensure!(v.0 >= 1, "{key}: must be at least 1");
    Ok(v.0 as usize)
}

impl BehaviorConfig {
    /// Applies defaults and checks values. Errors start with the key path below
    /// `behaviors.<name>.`.
    pub fn resolve(mut self, name: &str) -> anyhow::Result<TrainerConfig> {
        let algorithm = self.hyperparameters.resolve(self.trainer_type)?;
        let n = &self.network_settings;
        let hidden_units = at_least_one("network_settings.hidden_units", n.hidden_units)?;
        let num_layers = at_least_one("network_settings.num_layers", n.num_layers)?;
        let (memory_size, sequence_length) = n.memory_sizes(self.trainer_type)?;
        // SAC's Q networks read raw observations; a normaliser on its actor alone would
        // make the two disagree, so the key is refused rather than silently ignored.
        anyhow::ensure!(
            !(n.normalize && self.trainer_type == TrainerType::Sac),
            "network_settings.normalize: observation normalisation is implemented for PPO only"
        );
        let extrinsic = self.reward_signals.resolve()?;
        if let Some(b) = &self.behavioral_cloning {
            b.check(self.trainer_type)?;
        }
        let time_horizon = at_least_one("time_horizon", self.time_horizon)?;
        let summary_freq = at_least_one("summary_freq", self.summary_freq)? as u64;
        let checkpoint_interval = at_least_one("checkpoint_interval", self.checkpoint_interval)? as u64;
        let keep_checkpoints = at_least_one("keep_checkpoints", self.keep_checkpoints)?;
        Ok(TrainerConfig {
            behavior: name.to_string(),
            algorithm,
            hidden_units,
            num_layers,
            normalize: n.normalize,
            memory_size,
            sequence_length,
            mask_unsafe_moves: n.mask_unsafe_moves,
            gail: self.reward_signals.gail.clone(),
            curiosity: self.reward_signals.curiosity.clone(),
            shaping: self
                .reward_signals
                .shaping
                .clone()
                .map(|sh| ShapingSettings { gamma: Some(sh.gamma.unwrap_or(0.0)), ..sh }),
            bc: self.behavioral_cloning.clone(),
            extrinsic,
            max_steps: self.max_steps.0,
            time_horizon,
            summary_freq,
            checkpoint_interval,
            keep_checkpoints,
            file: self,
        })
    }
}

impl Hyperparameters {
    /// The trainer's hyperparameters. The defaults are written into `self` too, so that
    /// the resolved file spells out every key.
    fn resolve(&mut self, trainer: TrainerType) -> anyhow::Result<Algorithm> {
        self.refuse_other_trainers_keys(trainer)?;
        let lr = positive("hyperparameters.learning_rate", *self.learning_rate.get_or_insert(3e-4))?;
        let lr_schedule = *self.learning_rate_schedule.get_or_insert(match trainer {
            TrainerType::Ppo => Schedule::Linear,
            TrainerType::Sac => Schedule::Constant,
        });
        Ok(match trainer {
            TrainerType::Ppo => Algorithm::Ppo(self.ppo(lr, lr_schedule)?),
            TrainerType::Sac => Algorithm::Sac(self.sac(lr, lr_schedule)?),
        })
    }

    fn refuse_other_trainers_keys(&self, trainer: TrainerType) -> anyhow::Result<()> {
        let ppo_only = [
            ("beta", self.beta.is_some()),
            ("epsilon", self.epsilon.is_some()),
            ("lambd", self.lambd.is_some()),
            ("num_epoch", self.num_epoch.is_some()),
            ("beta_schedule", self.beta_schedule.is_some()),
            ("epsilon_schedule", self.epsilon_schedule.is_some()),
        ];
        let sac_only = [
            ("buffer_init_steps", self.buffer_init_steps.is_some()),
            ("tau", self.tau.is_some()),
            ("steps_per_update", self.steps_per_update.is_some()),
            ("init_entcoef", self.init_entcoef.is_some()),
            ("save_replay_buffer", self.save_replay_buffer.is_some()),
            ("reward_signal_steps_per_update", self.reward_signal_steps_per_update.is_some()),
        ];
        let (wrong, kind) = match trainer {
            TrainerType::Ppo => (sac_only, "a SAC"),
            TrainerType::Sac => (ppo_only, "a PPO"),
        };
        if let Some((key, _)) = wrong.iter().find(|(_, set)| *set) {
            anyhow::bail!("hyperparameters.{key}: is {kind} key, but trainer_type is {trainer:?}");
        }
        Ok(())
    }

    /// `batch_size` and `buffer_size` with the trainer's defaults.
    fn batch_and_buffer(&mut self, batch: u64, buffer: u64) -> anyhow::Result<(usize, usize)> {
        let batch_size = at_least_one("hyperparameters.batch_size", *self.batch_size.get_or_insert(Count(batch)))?;
        let buffer_size = at_least_one("hyperparameters.buffer_size", *self.buffer_size.get_or_insert(Count(buffer)))?;
        anyhow::ensure!(
            buffer_size >= batch_size,
            "hyperparameters.buffer_size: {buffer_size} is smaller than batch_size {batch_size}"
        );
        Ok((batch_size, buffer_size))
    }

    fn ppo(&mut self, learning_rate: f64, learning_rate_schedule: Schedule) -> anyhow::Result<PpoHyper> {
        let (batch_size, buffer_size) = self.batch_and_buffer(1024, 10_240)?;
        Ok(PpoHyper {
            batch_size,
            buffer_size,
            learning_rate,
            learning_rate_schedule,
            beta: positive("hyperparameters.beta", *self.beta.get_or_insert(5e-3))?,
            beta_schedule: *self.beta_schedule.get_or_insert(learning_rate_schedule),
            epsilon: positive("hyperparameters.epsilon", *self.epsilon.get_or_insert(0.2))?,
            epsilon_schedule: *self.epsilon_schedule.get_or_insert(learning_rate_schedule),
            lambd: unit("hyperparameters.lambd", *self.lambd.get_or_insert(0.95))?,
            num_epoch: at_least_one("hyperparameters.num_epoch", *self.num_epoch.get_or_insert(Count(3)))?,
        })
    }

    fn sac(&mut self, learning_rate: f64, learning_rate_schedule: Schedule) -> anyhow::Result<SacHyper> {
        let (batch_size, buffer_size) = self.batch_and_buffer(128, 50_000)?;
        anyhow::ensure!(
            !*self.save_replay_buffer.get_or_insert(false),
            "hyperparameters.save_replay_buffer: saving the replay buffer is not supported; set it to false"
        );
        let steps_per_update = positive("hyperparameters.steps_per_update", *self.steps_per_update.get_or_insert(1.0))?;
        Ok(SacHyper {
            batch_size,
            buffer_size,
            learning_rate,
            learning_rate_schedule,
            buffer_init_steps: self.buffer_init_steps.get_or_insert(Count(0)).0,
            tau: unit("hyperparameters.tau", *self.tau.get_or_insert(0.005))?,
            steps_per_update,
            init_entcoef: positive("hyperparameters.init_entcoef", *self.init_entcoef.get_or_insert(1.0))?,
            reward_signal_steps_per_update: positive(
                "hyperparameters.reward_signal_steps_per_update",
                *self.reward_signal_steps_per_update.get_or_insert(steps_per_update),
            )?,
        })
    }
}

impl NetworkSettings {
    /// `memory`'s `memory_size` and `sequence_length`; both 0 without memory.
    fn memory_sizes(&self, trainer: TrainerType) -> anyhow::Result<(usize, usize)> {
        let (memory_size, sequence_length) = match &self.memory {
            None => (0, 0),
            Some(m) => {
                let size = at_least_one("network_settings.memory.memory_size", m.memory_size)?;
                anyhow::ensure!(
                    size >= 2 && size % 2 == 0,
                    "network_settings.memory.memory_size: {size} must be even (half hidden state, half cell state)"
                );
                (size, at_least_one("network_settings.memory.sequence_length", m.sequence_length)?)
            }
        };
        if memory_size > 0 {
            anyhow::ensure!(
                trainer == TrainerType::Ppo,
                "network_settings.memory: recurrent networks are implemented for PPO only"
            );
        }
        Ok((memory_size, sequence_length))
    }
}

impl RewardSignals {
    /// The extrinsic signal; with GAIL alone, one of strength 0, since the trainers always
    /// carry an extrinsic value head.
    fn resolve(&self) -> anyhow::Result<ExtrinsicSettings> {
        anyhow::ensure!(
            self.extrinsic.is_some() || self.gail.is_some(),
            "reward_signals: needs extrinsic, gail or both"
        );
        let extrinsic = self.extrinsic.clone().unwrap_or(ExtrinsicSettings { gamma: 0.99, strength: 0.0 });
        unit("reward_signals.extrinsic.gamma", extrinsic.gamma)?;
        anyhow::ensure!(
            extrinsic.strength.is_finite() && extrinsic.strength >= 0.0,
            "reward_signals.extrinsic.strength: must be a non-negative number"
        );
        if let Some(g) = &self.gail {
            unit("reward_signals.gail.gamma", g.gamma)?;
            positive("reward_signals.gail.strength", g.strength)?;
            positive("reward_signals.gail.learning_rate", g.learning_rate)?;
            at_least_one("reward_signals.gail.encoding_size", g.encoding_size)?;
            anyhow::ensure!(!g.demo_path.is_empty(), "reward_signals.gail.demo_path: must name a demo file");
        }
        if let Some(c) = &self.curiosity {
            unit("reward_signals.curiosity.gamma", c.gamma)?;
            positive("reward_signals.curiosity.strength", c.strength)?;
            positive("reward_signals.curiosity.learning_rate", c.learning_rate)?;
            at_least_one("reward_signals.curiosity.encoding_size", c.encoding_size)?;
        }
        if let Some(sh) = &self.shaping {
            if let Some(g) = sh.gamma {
                unit("reward_signals.shaping.gamma", g)?;
            }
            positive("reward_signals.shaping.strength", sh.strength)?;
        }
        Ok(extrinsic)
    }
}

impl BcSettings {
    fn check(&self, trainer: TrainerType) -> anyhow::Result<()> {
        anyhow::ensure!(trainer == TrainerType::Ppo, "behavioral_cloning: implemented for PPO only");
        positive("behavioral_cloning.strength", self.strength)?;
        anyhow::ensure!(!self.demo_path.is_empty(), "behavioral_cloning.demo_path: must name a demo file");
        if let Some(x) = self.batch_size {
            at_least_one("behavioral_cloning.batch_size", x)?;
        }
        if let Some(x) = self.num_epoch {
            at_least_one("behavioral_cloning.num_epoch", x)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> TrainerConfig {
        TrainerConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)).unwrap()
    }

    #[test]
    fn shipped_configs_hold_the_papers_table_3() {
        for name in ["ppo.yaml", "proposed.yaml"] {
            let c = shipped(name);
            let h = c.ppo().unwrap();
            assert_eq!((h.batch_size, h.buffer_size, h.num_epoch), (1024, 16_384, 3), "{name}");
            assert_eq!(
                (h.learning_rate, c.hidden_units, c.num_layers, c.extrinsic.gamma),
                (3e-4, 128, 2, 0.99),
                "{name}"
            );
        }
        let p = shipped("proposed.yaml");
        assert_eq!(p.gail.as_ref().unwrap().strength, 0.01);
        assert_eq!(p.bc.as_ref().unwrap().strength, 0.5);
        assert_eq!((p.memory_size, p.sequence_length), (128, 64));
        let s = shipped("sac.yaml");
        assert!(matches!(s.algorithm, Algorithm::Sac(SacHyper { tau: 0.005, .. })));
        for name in ["ppo-shaping.yaml", "sac-shaping.yaml"] {
            let sh = shipped(name).shaping.expect("shaping");
            assert_eq!((sh.gamma, sh.strength, sh.strict), (Some(0.0), 10.0, false), "{name}");
        }
    }

    #[test]
    fn every_shipped_config_resolves_and_reads_back_unchanged() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".yaml"))
            .collect();
        names.sort();
        assert_eq!(names, ["ppo-shaping.yaml", "ppo.yaml", "proposed.yaml", "sac-shaping.yaml", "sac.yaml"]);
        for name in &names {
            let c = shipped(name);
            let again = TrainerConfig::parse(&c.to_yaml().unwrap(), "resolved").unwrap();
            assert_eq!(again, c, "{name}");
        }
    }

    #[test]
    fn bad_keys_and_values_are_one_line_errors_naming_them() {
        let base = "behaviors:\n  L:\n    trainer_type: ppo\n";
        let cases = [
            (format!("{base}    hyperparameters:\n      batch_sise: 10\n"), "batch_sise"),
            (format!("{base}    hyperparameters:\n      tau: 0.1\n"), "hyperparameters.tau"),
            (format!("{base}    hyperparameters:\n      learning_rate: -1\n"), "learning_rate"),
            (format!("{base}    hyperparameters:\n      num_epoch: 2.5\n"), "whole number"),
            (format!("{base}    network_settings:\n      memory:\n        memory_size: 7\n"), "memory_size"),
            (format!("{base}    reward_signals:\n      gail:\n        strength: 0.1\n"), "demo_path"),
            (format!("{base}    max_steps: lots\n"), "max_steps"),
            ("behaviors:\n  L:\n    trainer_type: dqn\n".to_string(), "dqn"),
            (
                "behaviors:\n  L:\n    trainer_type: sac\n    network_settings:\n      normalize: true\n".to_string(),
                "normalize",
            ),
            (format!("{base}    network_settings:\n      mask_unsafe_moves: 1\n"), "mask_unsafe_moves"),
        ];
        for (text, needle) in cases {
            let e = TrainerConfig::parse(&text, "c.yaml").unwrap_err().to_string();
            assert!(e.contains(needle) && !e.contains('\n') && e.contains("c.yaml"), "{needle}: {e}");
        }
        let ok = TrainerConfig::parse(&format!("{base}    max_steps: 5.0e6\n"), "c.yaml").unwrap();
        assert_eq!(ok.max_steps, 5_000_000);
    }

    #[test]
    fn both_trainers_take_the_move_masks() {
        for trainer in ["ppo", "sac"] {
            let text = format!(
                "behaviors:\n  L:\n    trainer_type: {trainer}\n    network_settings:\n      mask_unsafe_moves: true\n"
            );
            assert!(TrainerConfig::parse(&text, "c.yaml").unwrap().mask_unsafe_moves, "{trainer}");
        }
    }

    #[test]
    fn left_out_keys_take_ml_agents_defaults() {
        let text =
            "behaviors:\n  L:\n    trainer_type: ppo\n    reward_signals:\n      gail:\n        demo_path: d.demo\n";
        let c = TrainerConfig::parse(text, "c.yaml").unwrap();
        let gail = c.gail.as_ref().expect("gail");
        // GAILSettings.use_actions is False in ML-Agents.
        assert!(!gail.use_actions);
        assert_eq!((gail.gamma, gail.strength), (0.99, 1.0));
    }
}
