//! What the algorithms collect from the factories and read back: a [`Rollout`] of steps of
//! every agent, on the host or with its columns left on the device ([`DeviceRollout`], its
//! observations in [`row_blocks`]), and the [`Collector`]'s per-agent episode bookkeeping,
//! carried from one rollout to the next. PPO collects rollouts and the reward signals
//! (GAIL, curiosity, shaping) add their rewards to them; SAC keeps its own replay buffer
//! but books its episodes with the same collector.

pub mod row_blocks;

use crate::learn::infer::policy::Policy;
use crate::learn::nn::model::{Memory, NetworkConfig};
use crate::learn::nn::tensor::{tensor2, to_ints, to_vec};
use crate::sim::vecenv::VecEnv;
use burn::prelude::*;
use row_blocks::RowBlocks;

/// `T` steps of `n` agents, step-major (index `t·n + a`).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    pub steps: usize,
    pub agents: usize,
    pub obs_len: usize,
    pub action_dim: usize,
    pub continuous: bool,
    pub heads: usize,
    /// Per step and agent; empty when the rollout stayed on the device
    /// ([`Rollout::device`]).
    pub obs: Vec<f32>,
    /// `--backend gpu` with nothing reading the observations on the host: what the
    /// policy saw and did, left on the device where the rollout ran, so that the update
    /// computes its advantages and gathers its minibatches there instead of reading the
    /// rollout back and uploading every minibatch (the observations alone are 247 MB per
    /// step at 65 536 paper-6 factories). `obs`, `last_obs`, `logp`, `values`,
    /// `last_values`, `seq_memory` and `unsafe_moves` are then empty unless something on
    /// the host reads them ([`Rollout::read_back`]); the host keeps what its statistics
    /// and checks read (actions, rewards, episode ends). When this is set, the update
    /// reads its columns from here.
    pub device: Option<DeviceRollout>,
    pub actions: Vec<u32>,
    pub actions_continuous: Vec<f32>,
    pub logp: Vec<f32>,
    /// `heads` per step and agent.
    pub values: Vec<f32>,
    /// `heads` per step and agent: column 0 extrinsic (× strength), others filled later.
    pub rewards: Vec<f32>,
    /// The episode ended (by time-out) in this step.
    pub dones: Vec<bool>,
    /// V(observation after the last step), `heads` per agent.
    pub last_values: Vec<f32>,
    /// The observation after the last step, per agent.
    pub last_obs: Vec<f32>,
    /// With memory: the memory at each sequence start, `[chunk][4][agent][hidden]`.
    pub seq_memory: Vec<Vec<f32>>,
    /// Raw extrinsic reward per step and agent (before `extrinsic_strength`).
    pub extrinsic: Vec<f32>,
    /// The environment's `unsafe_moves` bits per step and agent, for a policy that masks
    /// them (empty otherwise).
    pub unsafe_moves: Vec<u32>,
}

/// The columns of a rollout kept on the device ([`Rollout::device`]), one row per step
/// and agent in the rollout's order (`t·agents + a`).
#[derive(Clone, Debug)]
pub struct DeviceRollout {
    /// `[rows, obs_len]`, in blocks of whole steps (the one column that outgrows a storage
    /// binding at scale, see [`row_blocks`]).
    pub obs: RowBlocks,
    /// The policy-head rows of the actions taken, `[rows, action_dim]`: one-hot, or the
    /// continuous values ([`Rollout::action_rows`]).
    pub actions: Tensor<2>,
    /// `[rows]`.
    pub logp: Tensor<1>,
    /// `[rows, heads]`.
    pub values: Tensor<2>,
    /// V(observation after the last step), `[agents, heads]`.
    pub last_values: Tensor<2>,
    /// The observation after the last step, `[agents, obs_len]`.
    pub last_obs: Tensor<2>,
    /// For a policy that masks: the environment's `unsafe_moves` bits, `[rows]`.
    pub unsafe_moves: Option<Tensor<1, Int>>,
    /// With memory: the memory at each sequence start, per part `[chunks · agents,
    /// hidden]`, row `chunk · agents + a` (a training unit's number, see PPO's `Units`).
    pub seq_memory: Option<Memory>,
}

impl Rollout {
    /// A rollout of `steps` steps of `agents` agents of network `c`, with room for the
    /// rewards of every signal and nothing else recorded yet.
    pub fn empty(steps: usize, agents: usize, c: &NetworkConfig) -> Self {
        Rollout {
            steps,
            agents,
            obs_len: c.obs_len,
            action_dim: c.action_dim,
            continuous: c.continuous,
            heads: c.value_heads,
            rewards: vec![0.0; steps * agents * c.value_heads],
            ..Rollout::default()
        }
    }

    /// The rollout with every column on the host and none on the device: a rollout kept
    /// on the device ([`Rollout::device`]) read back, in the host layout; a host rollout as
    /// it is.
    pub fn to_host(mut self) -> anyhow::Result<Rollout> {
        self.read_back()?;
        self.device = None;
        Ok(self)
    }

    /// Fills the host's fields of a rollout kept on the device from its tensors, in the
    /// host layout, for readers on the host (the normaliser, GAIL, curiosity, shaping),
    /// and keeps the tensors, so that the update still reads its columns on the device
    /// instead of uploading them again. A host rollout is left as it is.
    pub fn read_back(&mut self) -> anyhow::Result<()> {
        let Some(on) = self.device.clone() else { return Ok(()) };
        self.obs = on.obs.to_vec()?;
        self.logp = to_vec(on.logp)?;
        self.values = to_vec(on.values)?;
        self.last_values = to_vec(on.last_values)?;
        self.last_obs = to_vec(on.last_obs)?;
        if let Some(bits) = on.unsafe_moves {
            self.unsafe_moves = to_ints(bits)?.into_iter().map(|b| b as u32).collect();
        }
        if let Some(parts) = on.seq_memory {
            // Per chunk, the four parts' rows one after another.
            let [units, hidden] = parts[0].dims();
            let chunks = units / self.agents;
            let per_chunk = |p: &Tensor<2>| p.clone().reshape([chunks, self.agents * hidden]);
            let flat = to_vec(Tensor::cat(parts.iter().map(per_chunk).collect(), 1))?;
            self.seq_memory = flat.chunks(4 * self.agents * hidden).map(<[f32]>::to_vec).collect();
        }
        Ok(())
    }

    /// [`Rollout::seq_memory`] in the device layout ([`DeviceRollout::seq_memory`]): per
    /// part, row `chunk · agents + a`; `None` without memory.
    pub(crate) fn seq_memory_rows(&self, device: &Device) -> Option<Memory> {
        let n = self.agents;
        let hidden = self.seq_memory.first()?.len() / (4 * n);
        Some(std::array::from_fn(|p| {
            let part: Vec<f32> =
                self.seq_memory.iter().flat_map(|m| m[p * n * hidden..(p + 1) * n * hidden].iter().copied()).collect();
            tensor2(&part, self.seq_memory.len() * n, hidden, device)
        }))
    }

    /// The observation that followed sample `i` (the same agent's next one).
    pub fn next_obs(&self, i: usize) -> &[f32] {
        let (t, a, ol) = (i / self.agents, i % self.agents, self.obs_len);
        if t + 1 < self.steps {
            &self.obs[(i + self.agents) * ol..(i + self.agents + 1) * ol]
        } else {
            &self.last_obs[a * ol..(a + 1) * ol]
        }
    }

    /// Policy-head rows of the actions of steps `idx`: one-hot or continuous values.
    pub fn action_rows(&self, idx: &[usize], out: &mut Vec<f32>) {
        out.clear();
        for &i in idx {
            if self.continuous {
                out.extend_from_slice(&self.actions_continuous[i * self.action_dim..(i + 1) * self.action_dim]);
            } else {
                let start = out.len();
                out.resize(start + self.action_dim, 0.0);
                out[start + self.actions[i] as usize] = 1.0;
            }
        }
    }
}

/// Completed episodes and deliveries since the last summary.
#[derive(Clone, Debug, Default)]
pub struct EpisodeStats {
    pub returns: Vec<f64>,
    pub lengths: Vec<u32>,
    pub agent_steps: u64,
    pub delivered: u64,
    /// The raw extrinsic rewards of every agent step booked.
    pub reward_sum: f64,
}

/// Bricks delivered so far over all factories (what `Summary` counts).
pub fn bricks_delivered(env: &mut dyn VecEnv) -> anyhow::Result<u64> {
    Ok(env.stats()?.iter().map(|x| x.delivered as u64).sum())
}

/// Per-agent state carried from one rollout to the next.
pub struct Collector {
    pub memory: Option<Memory>,
    pub episode_return: Vec<f64>,
    pub episode_length: Vec<u32>,
    pub stats: EpisodeStats,
    delivered_before: u64,
}

impl Collector {
    pub fn new(policy: &Policy, env: &mut dyn VecEnv) -> anyhow::Result<Self> {
        let n = env.factories() * env.lifters();
        let delivered_before = bricks_delivered(env)?;
        Ok(Collector {
            memory: policy.model.zero_memory(n, &policy.device),
            episode_return: vec![0.0; n],
            episode_length: vec![0; n],
            stats: EpisodeStats::default(),
            delivered_before,
        })
    }

    /// Books agent `a`'s reward `r` of one step into its running episode, and the episode
    /// into the statistics when it `ended` in that step (both trainers call this).
    pub fn book(&mut self, a: usize, r: f32, ended: bool) {
        self.stats.reward_sum += r as f64;
        self.episode_return[a] += r as f64;
        self.episode_length[a] += 1;
        if ended {
            self.stats.returns.push(self.episode_return[a]);
            self.stats.lengths.push(self.episode_length[a]);
            self.episode_return[a] = 0.0;
            self.episode_length[a] = 0;
        }
    }

    pub fn take_stats(&mut self) -> EpisodeStats {
        std::mem::take(&mut self.stats)
    }

    /// Bricks delivered in the environment when deliveries were last counted.
    pub fn delivered_before(&self) -> u64 {
        self.delivered_before
    }

    pub fn set_delivered_before(&mut self, v: u64) {
        self.delivered_before = v;
    }

    /// Counts a finished rollout of `agent_steps` and the bricks delivered during it.
    pub(crate) fn finish_rollout(&mut self, agent_steps: u64, env: &mut dyn VecEnv) -> anyhow::Result<()> {
        self.stats.agent_steps += agent_steps;
        let delivered = bricks_delivered(env)?;
        self.stats.delivered += delivered - self.delivered_before;
        self.delivered_before = delivered;
        Ok(())
    }
}
