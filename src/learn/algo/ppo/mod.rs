//! Proximal Policy Optimization (ML-Agents semantics; docs/architecture.md#algorithms), top to bottom in this
//! file: collect, GAE, the epochs of minibatches, their losses and Adam's step. Beside it:
//! how a rollout and its update fit the device (`memory_plan.rs`), the rows each minibatch
//! takes (`minibatch.rs`), and the rollout of `--backend gpu`, kept on the device
//! ([`gpu_collect`]).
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
//!    `memory_plan::minibatch_units`): clipped surrogate (ε decayed linearly), clipped
//!    value loss, entropy bonus β (decayed linearly), Adam with a linearly decayed
//!    learning rate.
//!
//! With memory (LSTM), minibatches are made of whole sequences of `sequence_length`
//! steps of one lifter, each starting from the memory stored when the rollout reached it,
//! and the memory is zeroed where an episode starts inside a sequence.

pub mod gpu_collect;
mod memory_plan;
mod minibatch;

use super::schedule::Schedule;
use crate::learn::infer::policy::{Decision, Mode, Policy};
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::device::{DeviceLimits, device_limits};
use crate::learn::nn::model::{ActorCritic, NetworkConfig, evaluate};
use crate::learn::nn::rand::Rng;
use crate::learn::nn::tensor::{scalar, tensor2, to_vec};
use crate::learn::rollout::row_blocks::RowBlocks;
use crate::learn::rollout::{Collector, DeviceRollout, Rollout};
use crate::sim::state::World;
use crate::sim::vecenv::{Actions, VecEnv};
use burn::optim::GradientsParams;
use burn::prelude::*;
use minibatch::{Columns, Minibatch, Units};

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

/// PPO's hyperparameters, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct PpoHyper {
    pub batch_size: usize,
    pub buffer_size: usize,
    pub learning_rate: f64,
    pub learning_rate_schedule: Schedule,
    pub beta: f64,
    pub beta_schedule: Schedule,
    pub epsilon: f64,
    pub epsilon_schedule: Schedule,
    pub lambd: f64,
    pub num_epoch: usize,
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
    /// What the device holds ([`device_limits`]). The rollout's observations are split into
    /// blocks of at most one tensor ([`RowBlocks`]), a minibatch into passes
    /// ([`Ppo::units_per_pass`]), and one step's tensors, the rollout's other columns and
    /// the whole rollout with one unit of its update must fit ([`Ppo::ensure_tensors_fit`]).
    pub limits: DeviceLimits,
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
            limits: device_limits(device),
        })
    }

    pub fn policy(&self) -> Policy {
        Policy::new(self.network.clone(), self.model.clone())
    }

    /// Steps per agent in one rollout: the buffer's share, rounded up to whole training
    /// sequences (ML-Agents keeps whole trajectories too), so that no sequence is padding.
    pub fn rollout_steps(&self, agents: usize) -> usize {
        rollout_steps(self.hyper.buffer_size, agents, self.sequence_length)
    }

    /// Folds observations into the normaliser (a no-op unless `normalize` is on).
    pub fn update_normalizer(&mut self, obs: &[f32]) -> anyhow::Result<()> {
        self.model.normalizer = self.model.normalizer.clone().update(obs, self.network.obs_len)?;
        Ok(())
    }
}

/// [`Ppo::rollout_steps`] for a buffer of `buffer_size` steps and sequences of `sequence_length`.
fn rollout_steps(buffer_size: usize, agents: usize, sequence_length: usize) -> usize {
    buffer_size.div_ceil(agents).max(1).next_multiple_of(sequence_length.max(1))
}

impl Ppo {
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

/// [`gae`] as tensor ops, for a rollout kept on the device: every signal at once, column
/// k with discount `gammas[k]`, summed in f32 where [`gae`] sums in f64. `rewards` and
/// `values` are `[steps · n, heads]`, `dones` `[steps · n]`, `last_values` `[n, heads]`.
/// Returns (advantages, returns), `[steps · n, heads]`. One step back per iteration, a
/// handful of element-wise kernels on `[n, heads]` each.
#[allow(clippy::too_many_arguments)] // gae's own arguments, so the two read side by side
pub fn gae_tensors(
    steps: usize,
    n: usize,
    rewards: Tensor<2>,
    values: Tensor<2>,
    dones: Tensor<1, Bool>,
    last_values: Tensor<2>,
    gammas: &[f64],
    lambda: f64,
    time_horizon: usize,
) -> (Tensor<2>, Tensor<2>) {
    let h = gammas.len();
    let gamma = tensor2(&gammas.iter().map(|&g| g as f32).collect::<Vec<_>>(), 1, h, &values.device()).repeat_dim(0, n);
    let at = |x: &Tensor<2>, t: usize| x.clone().slice([t * n..(t + 1) * n, 0..h]);
    let mut back = Vec::with_capacity(steps);
    let mut next_adv: Option<Tensor<2>> = None;
    for t in (0..steps).rev() {
        let v = at(&values, t);
        let done = dones.clone().slice(t * n..(t + 1) * n).unsqueeze_dim::<2>(1).repeat_dim(1, h);
        let last = t + 1 == steps;
        // An episode end bootstraps from the step's own value (the module docs' rule).
        let next_value =
            if last { last_values.clone() } else { at(&values, t + 1) }.mask_where(done.clone(), v.clone());
        let delta = at(&rewards, t) + gamma.clone() * next_value - v;
        let a = match next_adv {
            Some(next) if !(t + 1).is_multiple_of(time_horizon) => {
                delta + (gamma.clone() * next).mul_scalar(lambda).mask_fill(done, 0.0)
            }
            _ => delta,
        };
        next_adv = Some(a.clone());
        back.push(a);
    }
    back.reverse();
    let adv = Tensor::cat(back, 0);
    (adv.clone(), adv + values)
}

impl Ppo {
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

    /// [`Ppo::advantages`] of a rollout kept on the device, as tensor ops there
    /// ([`gae_tensors`], in f32): advantages `[rows]`, returns `[rows, heads]`. The
    /// rewards (every signal's) and the episode ends come from the host, where the
    /// statistics read them anyway: a float per signal and an end flag a row, once per
    /// rollout.
    pub fn advantages_on_device(&self, ro: &Rollout, on: &DeviceRollout) -> (Tensor<1>, Tensor<2>) {
        let (rows, h) = (ro.steps * ro.agents, ro.heads);
        let device = on.values.device();
        let dones = Tensor::<1, Bool>::from_data(TensorData::new(ro.dones.clone(), [rows]), &device);
        let gammas: Vec<f64> = self.signals.iter().map(|s| s.gamma).collect();
        let (adv, returns) = gae_tensors(
            ro.steps,
            ro.agents,
            tensor2(&ro.rewards, rows, h, &device),
            on.values.clone(),
            dones,
            on.last_values.clone(),
            &gammas,
            self.hyper.lambd,
            self.time_horizon,
        );
        let adv = adv.mean_dim(1).squeeze_dim::<1>(1);
        let centred = adv.clone() - adv.mean().repeat_dim(0, rows);
        let std = centred.clone().powi_scalar(2).mean().sqrt().add_scalar(1e-8);
        (centred / std.repeat_dim(0, rows), returns)
    }
}

impl Ppo {
    /// Step 4: `num_epoch` passes of minibatch updates. `progress` ∈ [0, 1] drives the
    /// linear schedules.
    pub fn update(&mut self, ro: &Rollout, progress: f64) -> anyhow::Result<PpoLosses> {
        let at = self.scheduled(progress);
        let units = Units::new(ro, self.sequence_length);
        let columns = self.columns(ro, &units);
        let (per_batch, per_pass) = self.minibatch_plan(ro.steps, ro.agents);
        let mut sums = LossSums::default();
        // As ML-Agents, whole minibatches only: the remainder of an epoch's shuffle waits
        // for the next epoch (a buffer smaller than one minibatch is one minibatch).
        let whole = (units.count / per_batch).max(1);
        for _ in 0..self.hyper.num_epoch {
            let order = self.rng.permutation(units.count);
            for chunk in order.chunks(per_batch).take(whole) {
                let (grads, losses) = self.minibatch_gradients(ro, &units, &columns, chunk, per_pass, &at);
                // Cloning a module clones tensor handles, not data.
                self.model = self.optim.step_params(at.lr, self.model.clone(), grads);
                sums.add(losses);
            }
        }
        sums.means(&at)
    }

    /// The schedules' values at `progress` ∈ [0, 1] of training.
    fn scheduled(&self, progress: f64) -> Scheduled {
        let h = &self.hyper;
        Scheduled {
            lr: h.learning_rate_schedule.at(h.learning_rate, LR_FLOOR, progress),
            eps: h.epsilon_schedule.at(h.epsilon, EPSILON_FLOOR, progress),
            beta: h.beta_schedule.at(h.beta, BETA_FLOOR, progress),
        }
    }

    /// The gradients of one minibatch, the training units `chunk`, and its policy loss,
    /// value loss and entropy. A minibatch whose tensors would outgrow one that the device
    /// can hold, or the memory the rollout leaves, is taken in passes of `per_pass` whole
    /// units, their gradients summed: the same step.
    fn minibatch_gradients(
        &self,
        ro: &Rollout,
        units: &Units,
        columns: &Columns<RowBlocks>,
        chunk: &[usize],
        per_pass: usize,
        at: &Scheduled,
    ) -> (Vec<GradientsParams>, [Tensor<1>; 3]) {
        let valid = units.valid(ro, chunk);
        let mut grads = Vec::new();
        let mut losses = [None, None, None];
        for pass in chunk.chunks(per_pass) {
            let mb = units.gather(ro, columns, pass, &self.device);
            let (pass_grads, parts) = self.pass_gradients(&mb, units.len, valid, at.eps, at.beta);
            grads.extend(pass_grads);
            for (acc, x) in losses.iter_mut().zip(parts) {
                accumulate(acc, x);
            }
        }
        (grads, losses.map(|l| l.expect("a minibatch has a pass")))
    }

    /// One pass of a minibatch (`mb`, of units of `len` steps): the gradients of its share
    /// of the minibatch's loss, whose masked means divide by the minibatch's `valid` steps,
    /// and its shares of the policy loss, the value loss and the entropy.
    fn pass_gradients(
        &self,
        mb: &Minibatch,
        len: usize,
        valid: f32,
        eps: f64,
        beta: f64,
    ) -> (Vec<GradientsParams>, [Tensor<1>; 3]) {
        let Minibatch { rows: mb, mask } = mb;
        let masked_mean = |x: Tensor<1>| (x * mask.clone()).sum().div_scalar(valid);
        let (model, seqs) = (&self.model, mb.obs.dims()[0] / len);
        // The actor and the critic share no trained parameter, so the loss's gradient is
        // the actor's terms' for the actor and the critic's for the critic: the two halves
        // run forward and backward on two threads.
        let ((actor_grads, policy_loss, entropy), (critic_grads, value_loss)) = rayon::join(
            || {
                let out = match &mb.seq_memory {
                    None => model.policy_out(mb.obs.clone(), None).0,
                    Some(mem) => model.policy_out_sequences(mb.obs.clone(), seqs, len, mem, mb.keep.clone()),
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
                let values = match &mb.seq_memory {
                    None => model.values(mb.obs.clone(), None).0,
                    Some(mem) => model.values_sequences(mb.obs.clone(), seqs, len, mem, mb.keep.clone()),
                };
                let clipped = mb.old_values.clone() + (values.clone() - mb.old_values.clone()).clamp(-eps, eps);
                let l1 = (mb.returns.clone() - values).powi_scalar(2);
                let l2 = (mb.returns.clone() - clipped).powi_scalar(2);
                let heads = l1.dims()[1] as f32;
                let value_loss = masked_mean(l1.max_pair(l2).sum_dim(1).squeeze_dim(1)).div_scalar(heads);
                (value_loss.clone().mul_scalar(0.5).backward(), value_loss.detach())
            },
        );
        let grads = [actor_grads, critic_grads].map(|g| GradientsParams::from_grads(g, model));
        (grads.into(), [policy_loss.inner(), value_loss.inner(), entropy.inner()])
    }
}

/// The schedules' values for one update: learning rate, clipping ε and entropy bonus β.
struct Scheduled {
    lr: f64,
    eps: f64,
    beta: f64,
}

/// The minibatches' losses summed on the device, read back once at the end of the update.
#[derive(Default)]
struct LossSums {
    /// Policy loss, value loss, entropy.
    sums: [Option<Tensor<1>>; 3],
    batches: usize,
}

impl LossSums {
    fn add(&mut self, [policy, value, entropy]: [Tensor<1>; 3]) {
        // ML-Agents logs the policy loss's magnitude ("Losses/Policy Loss").
        for (acc, x) in self.sums.iter_mut().zip([policy.abs(), value, entropy]) {
            accumulate(acc, x);
        }
        self.batches += 1;
    }

    /// The means over the update's minibatches, with the schedules' values they took.
    fn means(self, at: &Scheduled) -> anyhow::Result<PpoLosses> {
        let batches = self.batches;
        let mean = |acc: Option<Tensor<1>>| -> anyhow::Result<f32> {
            Ok(acc.map(scalar).transpose()?.unwrap_or(f32::NAN) / batches as f32)
        };
        let [policy, value, entropy] = self.sums;
        Ok(PpoLosses {
            policy: mean(policy)?,
            value: mean(value)?,
            entropy: mean(entropy)?,
            learning_rate: at.lr,
            epsilon: at.eps,
            beta: at.beta,
        })
    }
}

/// Adds `x` to the sum in `acc`, which starts as `x`.
fn accumulate(acc: &mut Option<Tensor<1>>, x: Tensor<1>) {
    *acc = Some(match acc.take() {
        Some(a) => a + x,
        None => x,
    })
}

#[cfg(test)]
mod tests {
    use super::memory_plan::minibatch_units;
    use super::*;
    use crate::learn::nn::tensor::tensor1;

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

    /// `configs/ppo.yaml`'s hyperparameters but for the batch and buffer sizes.
    pub(super) fn sized(batch_size: usize, buffer_size: usize) -> PpoHyper {
        use crate::learn::algo::schedule::Schedule::Linear;
        PpoHyper {
            batch_size,
            buffer_size,
            learning_rate: 3e-4,
            learning_rate_schedule: Linear,
            beta: 5e-3,
            beta_schedule: Linear,
            epsilon: 0.2,
            epsilon_schedule: Linear,
            lambd: 0.95,
            num_epoch: 3,
        }
    }

    fn noise(rng: &mut Rng, len: usize) -> Vec<f32> {
        (0..len).map(|_| rng.normal() as f32).collect()
    }

    /// The tensor GAE is the host's, every head with its own γ, through episode ends,
    /// `time_horizon` cuts and the rollout's end.
    #[test]
    fn gae_tensors_is_gae() {
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        let mut rng = Rng::new(7);
        let (steps, n, h, lambda) = (37, 3, 2, 0.9);
        let rows = steps * n;
        let gammas = [0.97, 0.8];
        let (r, v, last) = (noise(&mut rng, rows * h), noise(&mut rng, rows * h), noise(&mut rng, n * h));
        let d: Vec<bool> = (0..rows).map(|_| rng.unit() < 0.08).collect();
        assert!(d.iter().any(|&x| x), "no episode end to test");
        for th in [5, 64] {
            let (adv, ret) = gae_tensors(
                steps,
                n,
                tensor2(&r, rows, h, &device),
                tensor2(&v, rows, h, &device),
                Tensor::from_data(TensorData::new(d.clone(), [rows]), &device),
                tensor2(&last, n, h, &device),
                &gammas,
                lambda,
                th,
            );
            let (adv, ret) = (to_vec(adv).unwrap(), to_vec(ret).unwrap());
            for (k, &gamma) in gammas.iter().enumerate() {
                let column = |x: &[f32], len: usize| (0..len).map(|i| x[i * h + k]).collect::<Vec<_>>();
                let (want_adv, want_ret) =
                    gae(steps, n, &column(&r, rows), &column(&v, rows), &d, &column(&last, n), gamma, lambda, th);
                for i in 0..rows {
                    let near = |a: f32, b: f32| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
                    assert!(
                        near(adv[i * h + k], want_adv[i]) && near(ret[i * h + k], want_ret[i]),
                        "time horizon {th}, head {k}, step {}, agent {}: advantage {} vs {}, return {} vs {}",
                        i / n,
                        i % n,
                        adv[i * h + k],
                        want_adv[i],
                        ret[i * h + k],
                        want_ret[i]
                    );
                }
            }
        }
    }

    /// A host rollout's columns as a device rollout would hold them, on `device`: the
    /// observations in blocks of two steps, as a rollout too large for one binding is.
    fn on_device(ro: &Rollout, device: &Device) -> Rollout {
        let (rows, n, h, ad) = (ro.steps * ro.agents, ro.agents, ro.heads, ro.action_dim);
        let mut actions = vec![];
        ro.action_rows(&(0..rows).collect::<Vec<_>>(), &mut actions);
        let bits: Vec<i32> = ro.unsafe_moves.iter().map(|&b| b as i32).collect();
        let on = DeviceRollout {
            obs: RowBlocks::upload(&ro.obs, rows, ro.obs_len, 2 * n, device),
            actions: tensor2(&actions, rows, ad, device),
            logp: tensor1(&ro.logp, device),
            values: tensor2(&ro.values, rows, h, device),
            last_values: tensor2(&ro.last_values, n, h, device),
            last_obs: tensor2(&ro.last_obs, n, ro.obs_len, device),
            unsafe_moves: (!bits.is_empty()).then(|| Tensor::from_data(TensorData::new(bits, [rows]), device)),
            seq_memory: ro.seq_memory_rows(device),
        };
        Rollout {
            device: Some(on),
            obs: vec![],
            logp: vec![],
            values: vec![],
            last_values: vec![],
            last_obs: vec![],
            unsafe_moves: vec![],
            seq_memory: vec![],
            ..ro.clone()
        }
    }

    /// A trainer with LSTM sequences of 4, masked moves and two reward signals, and a
    /// rollout of it on 4 one-bay factories with episodes of 7 decisions, so that some
    /// end inside a sequence and some sequences start with memory; the second signal's
    /// rewards are noise. `trainer()` gives a fresh trainer each call, all alike.
    pub(super) fn lstm_rollout() -> (impl Fn() -> Ppo, Rollout) {
        use crate::sim::vecenv::CpuVecEnv;
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        let s = crate::learn::train::testbed::one_bay(35);
        let network = NetworkConfig::new(s.obs_len(), s.action_dim())
            .with_hidden_units(16)
            .with_memory_size(8)
            .with_mask_unsafe_moves(true)
            .with_value_heads(2)
            .with_seed(5);
        let hyper = PpoHyper {
            batch_size: 32,
            buffer_size: 64,
            learning_rate: 1e-3,
            learning_rate_schedule: crate::learn::algo::schedule::Schedule::Linear,
            beta: 1e-2,
            beta_schedule: crate::learn::algo::schedule::Schedule::Linear,
            epsilon: 0.2,
            epsilon_schedule: crate::learn::algo::schedule::Schedule::Linear,
            lambd: 0.95,
            num_epoch: 2,
        };
        let signals = || vec![Signal { name: "extrinsic", gamma: 0.99 }, Signal { name: "other", gamma: 0.9 }];
        let trainer = move || {
            let mut ppo = Ppo::new(hyper.clone(), signals(), network.clone(), &device, 3).unwrap();
            ppo.sequence_length = 4;
            ppo.time_horizon = 8;
            ppo
        };
        let mut collector = trainer();
        let mut env = CpuVecEnv::new(&s, 4).unwrap();
        let mut col = Collector::new(&collector.policy(), &mut env).unwrap();
        let mut ro = collector.collect(&mut env, &mut col).unwrap();
        let mut rng = Rng::new(9);
        for i in 0..ro.steps * ro.agents {
            ro.rewards[i * 2 + 1] = rng.normal() as f32;
        }
        assert_eq!((ro.steps, ro.seq_memory.len()), (16, 4));
        assert!(ro.dones.iter().any(|&d| d), "no episode ended inside the rollout");
        assert!(ro.unsafe_moves.iter().any(|&b| b != 0), "no move was masked");
        assert!(ro.seq_memory.iter().flatten().any(|&x| x != 0.0), "every sequence starts from zero memory");
        (trainer, ro)
    }

    /// The update of a rollout kept on the device (flex's CPU device here, as the GPU's
    /// in `kernels-tests/gpu_rollout.rs`) is the host's update of the same rollout: with
    /// LSTM sequences, episode ends inside them, masked moves and two reward signals
    /// ([`lstm_rollout`]). Only the advantages are summed differently (f32 tensor ops
    /// against f64), so the two agree to rounding, not bit for bit.
    #[test]
    fn an_update_on_the_device_is_the_host_update() {
        let (trainer, ro) = lstm_rollout();
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        // Collecting drew from the collector's random stream; these two start alike, so
        // their minibatches are the same.
        let (mut host, mut dev) = (trainer(), trainer());
        let moved = on_device(&ro, &device);
        assert!(
            moved.device.as_ref().unwrap().obs.blocks().len() > 2,
            "a rollout of {} steps in blocks of 2",
            ro.steps
        );
        let back = moved.clone().to_host().unwrap();
        let host_fields =
            |r: &Rollout| (r.obs.clone(), r.last_obs.clone(), r.logp.clone(), r.values.clone(), r.last_values.clone());
        assert_eq!(host_fields(&back), host_fields(&ro), "a device rollout read back is not the host rollout");
        assert_eq!((&back.unsafe_moves, &back.seq_memory), (&ro.unsafe_moves, &ro.seq_memory), "the same, read back");

        let (adv, returns) = host.advantages(&ro);
        let (dadv, dreturns) = dev.advantages_on_device(&moved, moved.device.as_ref().unwrap());
        let (dadv, dreturns) = (to_vec(dadv).unwrap(), to_vec(dreturns).unwrap());
        for (what, a, b) in [("advantage", &adv, &dadv), ("return", &returns, &dreturns)] {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert!((x - y).abs() <= 1e-5 * (1.0 + x.abs()), "row {i}: {what} {x} on the host, {y} on the device");
            }
        }

        let lh = host.update(&ro, 0.3).unwrap();
        let ld = dev.update(&moved, 0.3).unwrap();
        same_step(&trainer(), (&host, lh), (&dev, ld), "on the host", "on the device");
    }

    /// Two updates from `before`'s weights, `a` and `b` with their losses, took the same
    /// step: losses within 1e-4 relative, and the policy and value heads closer to each
    /// other than 1e-4 of how far the step moved them.
    fn same_step(before: &Ppo, a: (&Ppo, PpoLosses), b: (&Ppo, PpoLosses), a_is: &str, b_is: &str) {
        let ((a, la), (b, lb)) = (a, b);
        let near = |x: f32, y: f32| (x - y).abs() <= 1e-4 * (1.0 + x.abs());
        assert!(
            near(la.policy, lb.policy) && near(la.value, lb.value) && near(la.entropy, lb.entropy),
            "losses: {la:?} {a_is}, {lb:?} {b_is}"
        );
        let weights = |p: &Ppo| {
            let m = p.policy().model;
            [m.policy_head.weight.val(), m.value_heads.weight.val()].map(|w| to_vec(w).unwrap())
        };
        let (w0, wa, wb) = (weights(before), weights(a), weights(b));
        for (k, what) in ["policy head", "value heads"].iter().enumerate() {
            let moved_by: f32 = wa[k].iter().zip(&w0[k]).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
            let apart: f32 = wa[k].iter().zip(&wb[k]).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
            assert!(
                moved_by > 1e-3 && apart <= 1e-4 * moved_by,
                "{what}: the update moved a weight by up to {moved_by}, {a_is} and {b_is} {apart} apart"
            );
        }
    }

    /// A minibatch taken in passes (as when its tensors would outgrow one that the device
    /// can hold, or its working set the memory the rollout leaves) is the same step as one
    /// taken whole: passes of 3, 3 and 2 of its 8 sequences, with episode ends inside
    /// them, masked moves and two reward signals.
    #[test]
    fn an_update_in_passes_is_the_update_in_one() {
        let (trainer, ro) = lstm_rollout();
        let (rows, agents) = (ro.steps * ro.agents, ro.agents);
        let (mut whole, mut by_tensor, mut by_memory) = (trainer(), trainer(), trainer());
        let units = Units::new(&ro, by_tensor.sequence_length);
        let unit_bytes = (units.len * by_tensor.network.widest_row() * size_of::<f32>()) as u64;
        by_tensor.limits.largest_tensor = 3 * unit_bytes + unit_bytes / 2;
        let unit = by_memory.unit_pass_bytes(units.len);
        by_memory.limits.memory = Some(by_memory.rollout_bytes(rows as u64, agents) + 3 * unit + unit / 2);
        let per_batch = minibatch_units(rows, agents, units.len, &whole.hyper);
        for (ppo, limit) in [(&by_tensor, "largest tensor"), (&by_memory, "memory")] {
            assert_eq!(
                (ppo.units_per_pass(units.len, rows, agents), per_batch),
                (3, 8),
                "{limit}: units a pass, a minibatch"
            );
            let planned = ppo.planned_update_bytes(ro.steps, agents) - ppo.rollout_bytes(rows as u64, agents);
            assert_eq!(planned, 3 * unit, "{limit}: a pass of three units planned");
        }
        assert!(whole.units_per_pass(units.len, rows, agents) >= per_batch, "the CPU backend takes a minibatch whole");
        by_memory.ensure_tensors_fit(4, agents / 4).unwrap();

        let lw = whole.update(&ro, 0.3).unwrap();
        for (mut ppo, limit) in [(by_tensor, "by the largest tensor"), (by_memory, "by the memory")] {
            let lp = ppo.update(&ro, 0.3).unwrap();
            same_step(&trainer(), (&whole, lw), (&ppo, lp), "whole", &format!("in passes {limit}"));
        }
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
