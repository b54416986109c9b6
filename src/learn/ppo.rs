//! Proximal Policy Optimization, one file top to bottom (DESIGN §4, ML-Agents semantics):
//!
//! 1. [`Ppo::collect`]: step every lifter of every factory with the shared policy for
//!    `T = ⌈buffer_size / agents⌉` steps, storing observations, actions, log-probabilities,
//!    values (one head per reward signal) and extrinsic rewards.
//! 2. The caller may add other reward signals (GAIL) to the rollout.
//! 3. [`gae`]: advantages and returns per signal with that signal's γ and the shared λ.
//!    Every episode here ends by time-out, so an episode end is a truncation, not a
//!    terminal state: the return is bootstrapped. The simulator resets a factory inside
//!    the step that ends its episode, so the final observation is gone by then; its value
//!    is approximated by the value of the last observation before it (one 0.1 s step
//!    earlier). Rollout ends and `time_horizon` cuts bootstrap from the next observation.
//! 4. [`Ppo::update`]: advantages averaged over signals and normalised, then `num_epoch`
//!    passes over the buffer in shuffled minibatches of `batch_size` steps (k times that
//!    where one step of every agent fills the buffer and the rollout holds k buffers,
//!    [`minibatch_units`]): clipped
//!    surrogate (ε decayed linearly), clipped value loss, entropy bonus β (decayed
//!    linearly), Adam with a linearly decayed learning rate.
//!
//! With memory (LSTM), minibatches are made of whole sequences of `sequence_length`
//! steps of one lifter, each starting from the memory stored when the rollout reached it,
//! and the memory is zeroed where an episode starts inside a sequence.

use super::adam::{Adam, AdamConfig};
use super::config::PpoHyper;
use super::model::{ActorCritic, Memory, NetworkConfig, evaluate, mask_rows};
use super::policy::{Decision, Mode, Policy};
use super::rand::Rng;
use super::{tensor1, tensor2, to_vec};
use crate::sim::state::World;
use crate::sim::vecenv::{Actions, VecEnv};
use burn::prelude::*;

/// The smallest values the linear schedules decay to (ML-Agents' floors).
const LR_FLOOR: f64 = 1e-10;
const EPSILON_FLOOR: f64 = 0.1;
const BETA_FLOOR: f64 = 1e-5;

/// One reward signal: its discount and what it is called in the metrics.
#[derive(Clone, Debug)]
pub struct Signal {
    pub name: &'static str,
    pub gamma: f64,
}

/// `T` steps of `n` agents, step-major (index `t·n + a`).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    pub steps: usize,
    pub agents: usize,
    pub obs_len: usize,
    pub action_dim: usize,
    pub continuous: bool,
    pub heads: usize,
    /// Per step and agent; empty when the observations stayed on the device
    /// ([`Rollout::device_obs`]).
    pub obs: Vec<f32>,
    /// `--backend gpu` with nothing reading the observations on the host: the same
    /// observations, `[steps · agents, obs_len]`, left on the device where the rollout
    /// ran, so that the update gathers its minibatches there instead of reading the whole
    /// rollout back and uploading every minibatch (247 MB per step at 65 536 paper-6
    /// factories).
    pub device_obs: Option<Tensor<2>>,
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

/// Generalised advantage estimation for one signal (see the module docs for the
/// truncation rule). Returns (advantages, returns), indexed like the rollout.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    steps: usize,
    n: usize,
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    gamma: f64,
    lambda: f64,
    time_horizon: usize,
) -> (Vec<f32>, Vec<f32>) {
    let mut adv = vec![0f32; steps * n];
    let mut ret = vec![0f32; steps * n];
    for (a, &last_value) in last_values.iter().enumerate().take(n) {
        let mut next_adv = 0f64;
        for t in (0..steps).rev() {
            let i = t * n + a;
            let last = t + 1 == steps;
            let next_value = if dones[i] {
                values[i] as f64
            } else if last {
                last_value as f64
            } else {
                values[i + n] as f64
            };
            let continues = !dones[i] && !last && (t + 1) % time_horizon != 0;
            let delta = rewards[i] as f64 + gamma * next_value - values[i] as f64;
            let a_t = delta + if continues { gamma * lambda * next_adv } else { 0.0 };
            adv[i] = a_t as f32;
            ret[i] = (a_t + values[i] as f64) as f32;
            next_adv = a_t;
        }
    }
    (adv, ret)
}

/// Means over one update.
#[derive(Clone, Copy, Debug, Default)]
pub struct PpoLosses {
    pub policy: f32,
    pub value: f32,
    pub entropy: f32,
    pub learning_rate: f64,
    pub epsilon: f64,
    pub beta: f64,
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

pub struct Ppo {
    pub hyper: PpoHyper,
    pub signals: Vec<Signal>,
    pub network: NetworkConfig,
    /// On the training (autodiff) device.
    pub model: ActorCritic,
    pub optim: Adam,
    pub device: Device,
    pub rng: Rng,
    pub time_horizon: usize,
    /// Steps per training sequence (1 without memory; set from `memory.sequence_length`).
    pub sequence_length: usize,
    pub extrinsic_strength: f32,
}

impl Ppo {
    /// `device` is the inference device; training runs on its autodiff twin.
    pub fn new(
        hyper: PpoHyper,
        signals: Vec<Signal>,
        network: NetworkConfig,
        device: &Device,
        seed: u64,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(network.value_heads == signals.len(), "one value head per reward signal");
        let train_device = device.clone().autodiff();
        let model = ActorCritic::new(&network, &train_device)?;
        Ok(Ppo {
            hyper,
            signals,
            network,
            model,
            optim: Adam::new(AdamConfig::default()),
            device: train_device,
            rng: Rng::new(seed ^ 0x9907),
            time_horizon: 64,
            sequence_length: 1,
            extrinsic_strength: 1.0,
        })
    }

    pub fn policy(&self) -> Policy {
        Policy::new(self.network.clone(), self.model.clone())
    }

    /// Steps per agent in one rollout: the buffer's share, rounded up to whole training
    /// sequences (ML-Agents keeps whole trajectories too), so that no sequence is padding.
    pub fn rollout_steps(&self, agents: usize) -> usize {
        self.hyper.buffer_size.div_ceil(agents).max(1).next_multiple_of(self.sequence_length.max(1))
    }

    /// Folds observations into the normaliser (a no-op unless `normalize` is on).
    pub fn update_normalizer(&mut self, obs: &[f32]) -> anyhow::Result<()> {
        self.model.normalizer = self.model.normalizer.clone().update(obs, self.network.obs_len)?;
        Ok(())
    }

    /// Step 1: one rollout of `rollout_steps` steps with the current policy.
    pub fn collect(&mut self, env: &mut dyn VecEnv, col: &mut Collector) -> anyhow::Result<Rollout> {
        self.collect_seeing(env, col, None)
    }

    /// [`Ppo::collect`], with `see` shown the whole state before each decision (DAgger's
    /// labelling reads it there). Neither `see` nor the policy changes the state, so `see`
    /// runs on a second thread while the policy acts.
    pub fn collect_seeing(
        &mut self,
        env: &mut dyn VecEnv,
        col: &mut Collector,
        mut see: Option<&mut (dyn FnMut(&World) + Send)>,
    ) -> anyhow::Result<Rollout> {
        let policy = self.policy();
        let n = env.factories() * env.lifters();
        let lifters = env.lifters();
        let steps = self.rollout_steps(n);
        let c = &self.network;
        let mut ro = Rollout::empty(steps, n, c);
        ro.obs.reserve(steps * n * c.obs_len);
        let mut ended = vec![false; n];
        for t in 0..steps {
            if t % self.sequence_length == 0
                && let Some(m) = &col.memory
            {
                let mut flat = vec![];
                for part in m.iter() {
                    flat.extend(to_vec(part.clone())?);
                }
                ro.seq_memory.push(flat);
            }
            let masks = policy.unsafe_moves(env)?;
            let obs = env.observations()?.to_vec();
            let act = |rng: &mut _| policy.act(&obs, masks.as_deref(), col.memory.as_ref(), rng, Mode::Sample, true);
            let (d, mem): (Decision, _) = match see.as_mut() {
                Some(see) => {
                    let world = env.world()?;
                    rayon::join(|| see(world), || act(&mut self.rng)).1?
                }
                None => act(&mut self.rng)?,
            };
            ro.obs.extend_from_slice(&obs);
            ro.unsafe_moves.extend(masks.into_iter().flatten());
            if c.continuous {
                env.step(Actions::Continuous(&d.actions_continuous))?;
                ro.actions_continuous.extend_from_slice(&d.actions_continuous);
            } else {
                env.step(Actions::Discrete(&d.actions))?;
                ro.actions.extend_from_slice(&d.actions);
            }
            ro.logp.extend_from_slice(&d.logp);
            ro.values.extend_from_slice(&d.values);
            let dones = env.dones()?;
            let rewards = env.rewards()?;
            self.record_step(&mut ro, col, t, lifters, rewards, &dones, &mut ended);
            col.memory = mem.map(|m| policy.reset_memory(m, &ended));
        }
        let masks = policy.unsafe_moves(env)?;
        let obs = env.observations()?.to_vec();
        let (d, _) = policy.act(&obs, masks.as_deref(), col.memory.as_ref(), &mut self.rng, Mode::Greedy, true)?;
        ro.last_values = d.values;
        ro.last_obs = obs;
        col.finish_rollout((steps * n) as u64, env)?;
        Ok(ro)
    }

    /// Books step `t`'s extrinsic rewards (one per agent) and episode ends (one per
    /// factory) into the rollout and the collector's episode statistics; `ended` is set
    /// to the agents whose episode ended in it.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn record_step(
        &self,
        ro: &mut Rollout,
        col: &mut Collector,
        t: usize,
        lifters: usize,
        rewards: &[f32],
        dones: &[u32],
        ended: &mut [bool],
    ) {
        let (n, heads) = (ro.agents, ro.heads);
        for a in 0..n {
            let r = rewards[a];
            ro.rewards[(t * n + a) * heads] = r * self.extrinsic_strength;
            ro.extrinsic.push(r);
            ended[a] = dones[a / lifters] != 0;
            ro.dones.push(ended[a]);
            col.book(a, r, ended[a]);
        }
    }

    /// Step 3: advantages averaged over signals and normalised; returns per signal.
    pub fn advantages(&self, ro: &Rollout) -> (Vec<f32>, Vec<f32>) {
        let (steps, n, h) = (ro.steps, ro.agents, ro.heads);
        let len = steps * n;
        let mut adv = vec![0f32; len];
        let mut returns = vec![0f32; len * h];
        for (k, sig) in self.signals.iter().enumerate() {
            let column = |v: &[f32]| (0..len).map(|i| v[i * h + k]).collect::<Vec<f32>>();
            let last: Vec<f32> = (0..n).map(|a| ro.last_values[a * h + k]).collect();
            let (a, r) = gae(
                steps,
                n,
                &column(&ro.rewards),
                &column(&ro.values),
                &ro.dones,
                &last,
                sig.gamma,
                self.hyper.lambd,
                self.time_horizon,
            );
            for i in 0..len {
                adv[i] += a[i] / h as f32;
                returns[i * h + k] = r[i];
            }
        }
        let mean = adv.iter().map(|&x| x as f64).sum::<f64>() / len as f64;
        let var = adv.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / len as f64;
        let std = var.sqrt() + 1e-8;
        for x in &mut adv {
            *x = ((*x as f64 - mean) / std) as f32;
        }
        (adv, returns)
    }

    /// Step 4: `num_epoch` passes of minibatch updates. `progress` ∈ [0, 1] drives the
    /// linear schedules.
    pub fn update(&mut self, ro: &Rollout, progress: f64) -> anyhow::Result<PpoLosses> {
        let h = &self.hyper;
        let lr = h.learning_rate_schedule.at(h.learning_rate, LR_FLOOR, progress);
        let eps = h.epsilon_schedule.at(h.epsilon, EPSILON_FLOOR, progress);
        let beta = h.beta_schedule.at(h.beta, BETA_FLOOR, progress);
        let (adv, returns) = self.advantages(ro);
        let units = Units::new(ro, self.sequence_length);
        let per_batch = minibatch_units(ro.steps * ro.agents, ro.agents, units.len, h);
        let (mut sum_p, mut sum_v, mut sum_e, mut batches) =
            (None::<Tensor<1>>, None::<Tensor<1>>, None::<Tensor<1>>, 0usize);
        let add = |acc: &mut Option<Tensor<1>>, x: Tensor<1>| {
            *acc = Some(match acc.take() {
                Some(a) => a + x,
                None => x,
            })
        };
        // As ML-Agents, whole minibatches only: the remainder of an epoch's shuffle waits
        // for the next epoch (a buffer smaller than one minibatch is one minibatch).
        let whole = (units.count / per_batch).max(1);
        for _ in 0..h.num_epoch {
            let order = self.rng.permutation(units.count);
            for chunk in order.chunks(per_batch).take(whole) {
                let mb = units.gather(ro, chunk, &adv, &returns, &self.device);
                let mask_sum = mb.valid;
                let masked_mean = |x: Tensor<1>| (x * mb.mask.clone()).sum().div_scalar(mask_sum);
                let (model, seqs) = (&self.model, chunk.len());
                // The actor and the critic share no trained parameter, so the loss's
                // gradient is the actor's terms' for the actor and the critic's for the
                // critic: the two halves run forward and backward on two threads.
                let ((actor_grads, policy_loss, entropy), (critic_grads, value_loss)) = rayon::join(
                    || {
                        let out = match &mb.memory {
                            None => model.policy_out(mb.obs.clone(), None).0,
                            Some(mem) => {
                                model.policy_out_sequences(mb.obs.clone(), seqs, units.len, mem, mb.keep.clone())
                            }
                        };
                        let out = match &mb.move_mask {
                            Some(m) => out + m.clone(),
                            None => out,
                        };
                        let ev = evaluate(out, model.log_std.as_ref().map(|p| p.val()), mb.actions.clone());
                        let ratio = (ev.logp - mb.old_logp.clone()).exp();
                        let surr1 = ratio.clone() * mb.adv.clone();
                        let surr2 = ratio.clamp(1.0 - eps, 1.0 + eps) * mb.adv.clone();
                        let policy_loss = -masked_mean(surr1.min_pair(surr2));
                        let entropy = masked_mean(ev.entropy);
                        let grads = (policy_loss.clone() - entropy.clone().mul_scalar(beta)).backward();
                        (grads, policy_loss.detach(), entropy.detach())
                    },
                    || {
                        let values = match &mb.memory {
                            None => model.values(mb.obs.clone(), None).0,
                            Some(mem) => model.values_sequences(mb.obs.clone(), seqs, units.len, mem, mb.keep.clone()),
                        };
                        let clipped = mb.old_values.clone() + (values.clone() - mb.old_values.clone()).clamp(-eps, eps);
                        let l1 = (mb.returns.clone() - values).powi_scalar(2);
                        let l2 = (mb.returns.clone() - clipped).powi_scalar(2);
                        let heads = l1.dims()[1] as f32;
                        let value_loss = masked_mean(l1.max_pair(l2).sum_dim(1).squeeze_dim(1)).div_scalar(heads);
                        (value_loss.clone().mul_scalar(0.5).backward(), value_loss.detach())
                    },
                );
                // Cloning a module clones tensor handles, not data.
                self.model = self.optim.step_with(lr, self.model.clone(), [actor_grads, critic_grads]);
                // ML-Agents logs the policy loss's magnitude ("Losses/Policy Loss").
                add(&mut sum_p, policy_loss.inner().abs());
                add(&mut sum_v, value_loss.inner());
                add(&mut sum_e, entropy.inner());
                batches += 1;
            }
        }
        let mean = |acc: Option<Tensor<1>>| -> anyhow::Result<f32> {
            Ok(acc.map(super::scalar).transpose()?.unwrap_or(f32::NAN) / batches as f32)
        };
        Ok(PpoLosses {
            policy: mean(sum_p)?,
            value: mean(sum_v)?,
            entropy: mean(sum_e)?,
            learning_rate: lr,
            epsilon: eps,
            beta,
        })
    }
}

/// Units per minibatch, for a rollout of `rows` steps of `agents` agents in units of
/// `unit_len` steps: `batch_size` steps, as ML-Agents. But when one step of every agent
/// already fills the buffer (at 4096 paper-6 factories 24 576 agents, against the shipped
/// configs' `buffer_size` of 16 384), a rollout holds k buffers' worth of steps (k = 96
/// with sequences of 64), and minibatches of `batch_size` would make an update of
/// thousands of small steps, each one dispatch-bound on a GPU. There, as large-batch PPO
/// does, minibatches are k times larger: an epoch stays `buffer_size / batch_size`
/// minibatch steps, each seeing k times the experience. Below that (up to 2730 paper-6
/// factories with the shipped configs, every CPU run so far) nothing changes.
fn minibatch_units(rows: usize, agents: usize, unit_len: usize, h: &PpoHyper) -> usize {
    let buffer = h.buffer_size.max(1);
    let buffers = if agents >= buffer { (rows / buffer).max(1) } else { 1 };
    (h.batch_size * buffers / unit_len).max(1)
}

/// Training units: single steps, or sequences of `len` steps of one agent.
struct Units {
    /// Steps per unit.
    len: usize,
    count: usize,
}

/// One minibatch on the training device.
struct Minibatch {
    obs: Tensor<2>,
    actions: Tensor<2>,
    old_logp: Tensor<1>,
    adv: Tensor<1>,
    returns: Tensor<2>,
    old_values: Tensor<2>,
    /// 1 for real steps, 0 for the padding at the end of a short last sequence.
    mask: Tensor<1>,
    valid: f32,
    memory: Option<Memory>,
    /// `[rows, 1]`: 0 where a new episode starts inside a sequence (memory zeroed first).
    keep: Tensor<2>,
    /// What masking adds to the logits (`model::mask_rows`), for a policy that masks.
    move_mask: Option<Tensor<2>>,
}

impl Units {
    fn new(ro: &Rollout, len: usize) -> Self {
        let chunks = ro.steps.div_ceil(len);
        Units { len, count: chunks * ro.agents }
    }

    /// Rollout indices of the steps of unit `u` (None: padding).
    fn steps(&self, ro: &Rollout, u: usize) -> impl Iterator<Item = Option<usize>> + '_ {
        let n = ro.agents;
        // Single steps are numbered like the rollout; sequence u is chunk u / n of agent u % n.
        let (chunk, agent) = (u / n, u % n);
        let steps = ro.steps;
        (0..self.len).map(move |k| {
            let t = chunk * self.len + k;
            (t < steps).then_some(t * n + agent)
        })
    }

    fn gather(&self, ro: &Rollout, units: &[usize], adv: &[f32], returns: &[f32], device: &Device) -> Minibatch {
        let (ol, h, ad) = (ro.obs_len, ro.heads, ro.action_dim);
        let rows = units.len() * self.len;
        let mut idx = Vec::with_capacity(rows);
        let mut mask = Vec::with_capacity(rows);
        let mut keep = Vec::with_capacity(rows);
        for &u in units {
            let mut prev_done = false;
            for s in self.steps(ro, u) {
                idx.push(s.unwrap_or(0));
                mask.push(if s.is_some() { 1.0f32 } else { 0.0 });
                keep.push(if prev_done { 0.0f32 } else { 1.0 });
                prev_done = s.is_some_and(|i| ro.dones[i]);
            }
        }
        let obs = match &ro.device_obs {
            Some(all) => {
                let rows_at: Vec<i64> = idx.iter().map(|&i| i as i64).collect();
                let at = Tensor::<1, Int>::from_data(TensorData::new(rows_at, [rows]), &all.device());
                all.clone().select(0, at).to_device(device)
            }
            None => {
                let mut obs = Vec::with_capacity(rows * ol);
                for &i in &idx {
                    obs.extend_from_slice(&ro.obs[i * ol..(i + 1) * ol]);
                }
                tensor2(&obs, rows, ol, device)
            }
        };
        let mut old_values = Vec::with_capacity(rows * h);
        let mut rets = Vec::with_capacity(rows * h);
        for &i in &idx {
            old_values.extend_from_slice(&ro.values[i * h..(i + 1) * h]);
            rets.extend_from_slice(&returns[i * h..(i + 1) * h]);
        }
        let mut actions = vec![];
        ro.action_rows(&idx, &mut actions);
        let old_logp: Vec<f32> = idx.iter().map(|&i| ro.logp[i]).collect();
        let a: Vec<f32> = idx.iter().map(|&i| adv[i]).collect();
        let move_mask = (!ro.unsafe_moves.is_empty()).then(|| {
            let bits: Vec<u32> = idx.iter().map(|&i| ro.unsafe_moves[i]).collect();
            tensor2(&mask_rows(&bits, ad), rows, ad, device)
        });
        let memory = (!ro.seq_memory.is_empty()).then(|| {
            let hidden = ro.seq_memory[0].len() / (4 * ro.agents);
            let mut parts: [Vec<f32>; 4] = Default::default();
            for &u in units {
                let (chunk, agent) = (u / ro.agents, u % ro.agents);
                let m = &ro.seq_memory[chunk];
                for (p, part) in parts.iter_mut().enumerate() {
                    let start = (p * ro.agents + agent) * hidden;
                    part.extend_from_slice(&m[start..start + hidden]);
                }
            }
            parts.map(|p| tensor2(&p, units.len(), hidden, device))
        });
        Minibatch {
            obs,
            actions: tensor2(&actions, rows, ad, device),
            old_logp: tensor1(&old_logp, device),
            adv: tensor1(&a, device),
            returns: tensor2(&rets, rows, h, device),
            old_values: tensor2(&old_values, rows, h, device),
            valid: mask.iter().sum::<f32>().max(1.0),
            mask: tensor1(&mask, device),
            memory,
            keep: tensor2(&keep, rows, 1, device),
            move_mask,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition, term by term: A_t = Σ_k (γλ)^k δ_{t+k} up to and including the
    /// first step that does not continue.
    #[allow(clippy::too_many_arguments)] // gae's own arguments, so the two compare directly
    fn naive(
        steps: usize,
        n: usize,
        r: &[f32],
        v: &[f32],
        d: &[bool],
        last: &[f32],
        g: f64,
        l: f64,
        th: usize,
    ) -> Vec<f32> {
        let next_v = |t: usize, a: usize| {
            let i = t * n + a;
            if d[i] {
                v[i] as f64
            } else if t + 1 == steps {
                last[a] as f64
            } else {
                v[i + n] as f64
            }
        };
        let cont = |t: usize, a: usize| !d[t * n + a] && t + 1 < steps && !(t + 1).is_multiple_of(th);
        let mut out = vec![0f32; steps * n];
        for a in 0..n {
            for t in 0..steps {
                let mut acc = 0f64;
                let mut k = t;
                let mut w = 1f64;
                loop {
                    let i = k * n + a;
                    acc += w * (r[i] as f64 + g * next_v(k, a) - v[i] as f64);
                    if !cont(k, a) {
                        break;
                    }
                    w *= g * l;
                    k += 1;
                }
                out[t * n + a] = acc as f32;
            }
        }
        out
    }

    /// Minibatches are `batch_size` steps until one step of every agent fills the buffer;
    /// from there an epoch keeps `buffer_size / batch_size` minibatch steps.
    #[test]
    fn minibatches_grow_only_when_one_step_fills_the_buffer() {
        use crate::learn::config::Schedule::Linear;
        let h = PpoHyper {
            batch_size: 1024,
            buffer_size: 16384,
            learning_rate: 3e-4,
            learning_rate_schedule: Linear,
            beta: 5e-3,
            beta_schedule: Linear,
            epsilon: 0.2,
            epsilon_schedule: Linear,
            lambd: 0.95,
            num_epoch: 3,
        };
        // 64 paper-6 factories, sequences of 64: 64 steps of 384 agents, 1.5 buffers.
        assert_eq!(minibatch_units(64 * 384, 384, 64, &h), 16);
        // 2048 factories without memory: 2 steps of 12 288 agents, still batch_size.
        assert_eq!(minibatch_units(2 * 12_288, 12_288, 1, &h), 1024);
        // 4096 factories: one step of 24 576 agents is 1.5 buffers (k = 1); 64 steps
        // with memory are 96 buffers, so 96 times the sequences per minibatch.
        assert_eq!(minibatch_units(24_576, 24_576, 1, &h), 1024);
        assert_eq!(minibatch_units(64 * 24_576, 24_576, 64, &h), 96 * 16);
        let epoch = |rows: usize, agents: usize, len: usize| rows / len / minibatch_units(rows, agents, len, &h);
        assert_eq!(epoch(64 * 24_576, 24_576, 64), 16, "minibatch steps per epoch at 4096 factories");
        assert_eq!(epoch(16 * 393_216, 393_216, 16), 16, "minibatch steps per epoch at 65 536 factories");
    }

    #[test]
    fn gae_matches_the_naive_sum() {
        let mut rng = Rng::new(4);
        let (steps, n) = (37, 3);
        let r: Vec<f32> = (0..steps * n).map(|_| rng.normal() as f32).collect();
        let v: Vec<f32> = (0..steps * n).map(|_| rng.normal() as f32).collect();
        let d: Vec<bool> = (0..steps * n).map(|_| rng.unit() < 0.08).collect();
        let last = [0.5, -1.0, 2.0];
        for th in [5, 64] {
            let (adv, ret) = gae(steps, n, &r, &v, &d, &last, 0.97, 0.9, th);
            let want = naive(steps, n, &r, &v, &d, &last, 0.97, 0.9, th);
            for i in 0..steps * n {
                assert!((adv[i] - want[i]).abs() < 1e-4, "step {i}: {} vs {}", adv[i], want[i]);
                assert!((ret[i] - (want[i] + v[i])).abs() < 1e-4);
            }
        }
        // λ = 1 without cuts is the discounted return bootstrapped at the end.
        let (_, ret) = gae(3, 1, &[1.0, 1.0, 1.0], &[0.0; 3], &[false; 3], &[10.0], 0.5, 1.0, 64);
        assert!((ret[0] - (1.0 + 0.5 + 0.25 + 0.125 * 10.0)).abs() < 1e-6, "{ret:?}");
    }
}
