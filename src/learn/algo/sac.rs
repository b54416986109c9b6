//! Soft Actor-Critic for discrete actions (ML-Agents' SAC), one file:
//!
//! - a categorical policy π(·|s) (the actor half of [`ActorCritic`]) and twin Q networks
//!   that output Q(s, ·) for every action at once, with Polyak-averaged targets (τ);
//! - one Q stream per reward signal, as ML-Agents (extrinsic, then shaping), each with its
//!   own γ: target y_k = r_k + γ_k Σₐ′ π(a′|s′) (min Q̄₁,₂,k(s′, a′) − α log π(a′|s′));
//!   every episode end here is a time-out, so the target always bootstraps, and the
//!   transition whose next observation was replaced by the factory's reset is never drawn;
//! - policy loss Σₐ π(a|s)(α log π(a|s) − mean_k min Q₁,₂,k(s, a));
//! - automatic temperature: log α is trained so that the policy's entropy tracks
//!   0.2 · log |A| (ML-Agents' discrete target-entropy scale);
//! - with `mask_unsafe_moves`, the environment's unsafe moves get probability 0 wherever
//!   π is used: sampling, π(·|s) in the policy and temperature losses and π(·|s′) in the
//!   target, each from the masks stored with its row of the replay buffer;
//! - a replay buffer of `buffer_size` transitions ([`Replay`], compact); one gradient
//!   update per `steps_per_update` agent decisions once the buffer holds
//!   `max(batch_size, buffer_init_steps)` transitions, with no readback until the end of
//!   a [`Sac::run`].

use super::schedule::Schedule;
use crate::learn::infer::policy::{Mode, Policy};
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::model::{ActorCritic, NetworkConfig, Trunk, linear, mask_rows};
use crate::learn::nn::rand::Rng;
use crate::learn::nn::tensor::{one_hot, scalar, tensor2};
use crate::learn::rollout::{Collector, bricks_delivered};
use crate::sim::vecenv::{Actions, VecEnv};
use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use burn::tensor::f16;

pub const TARGET_ENTROPY_SCALE: f64 = 0.2;

/// SAC's hyperparameters, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct SacHyper {
    pub batch_size: usize,
    pub buffer_size: usize,
    pub learning_rate: f64,
    pub learning_rate_schedule: Schedule,
    pub buffer_init_steps: u64,
    pub tau: f64,
    pub steps_per_update: f64,
    pub init_entcoef: f64,
    pub reward_signal_steps_per_update: f64,
}

/// Q(s, ·) of every stream: an MLP trunk and one output per stream and action
/// (stream-major).
#[derive(Module, Debug)]
pub struct QNet {
    pub trunk: Trunk,
    pub head: Linear,
}

impl QNet {
    fn new(c: &NetworkConfig, streams: usize, rng: &mut Rng, device: &Device) -> Self {
        let c = NetworkConfig { memory_size: 0, ..c.clone() };
        let head = linear(c.hidden_units, streams * c.action_dim, 1.0, rng, device);
        QNet { trunk: Trunk::new(&c, rng, device), head }
    }
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<2> {
        self.head.forward(self.trunk.mlp(obs))
    }
}

#[derive(Module, Debug)]
pub struct TwinQ {
    pub q1: QNet,
    pub q2: QNet,
}

#[derive(Module, Debug)]
pub struct Temperature {
    pub log_alpha: Param<Tensor<1>>,
}

fn mix(target: Linear, online: &Linear, tau: f64) -> Linear {
    let m = |t: Tensor<2>, o: Tensor<2>| t.mul_scalar(1.0 - tau) + o.mul_scalar(tau);
    let w = Param::initialized(target.weight.id, m(target.weight.val(), online.weight.val().inner()));
    let b = match (target.bias, &online.bias) {
        (Some(tb), Some(ob)) => {
            Some(Param::initialized(tb.id, tb.val().mul_scalar(1.0 - tau) + ob.val().inner().mul_scalar(tau)))
        }
        (tb, _) => tb,
    };
    Linear { weight: w, bias: b }
}

/// target ← τ·online + (1 − τ)·target, layer by layer.
fn polyak(target: TwinQ, online: &TwinQ, tau: f64) -> TwinQ {
    let q = |t: QNet, o: &QNet| QNet {
        trunk: Trunk {
            layers: t.trunk.layers.into_iter().zip(&o.trunk.layers).map(|(a, b)| mix(a, b, tau)).collect(),
            lstm: None,
        },
        head: mix(t.head, &o.head, tau),
    };
    TwinQ { q1: q(target.q1, &online.q1), q2: q(target.q2, &online.q2) }
}

/// Transitions (s, a, r, s′) of every agent, in a ring of decisions. Each decision's
/// observations are stored once, as f16 (half the memory, and s′ is the next decision's
/// row rather than a second copy), so a million transitions of 157 floats take about
/// 300 MB. A transition is drawn only when its next row is there and its episode did not
/// end in it (the simulator resets a factory inside that decision, so the next row
/// belongs to a new episode).
pub struct Replay {
    agents: usize,
    obs_len: usize,
    slots: usize,
    obs: Vec<f16>,
    /// Each decision's `unsafe_moves` bits, for a policy that masks (empty otherwise):
    /// 4 bytes an agent and row, against 2 per observation float, and like the
    /// observations stored once, a row serving as s of its transition and s′ of the one
    /// before.
    unsafe_moves: Vec<u32>,
    actions: Vec<u32>,
    /// `streams` per transition.
    rewards: Vec<f32>,
    streams: usize,
    ended: Vec<bool>,
    /// Decisions written so far.
    written: usize,
}

/// A minibatch of transitions on the host, row by row.
struct Batch {
    obs: Vec<f32>,
    next: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    /// The `unsafe_moves` bits at s and at s′; empty unless the replay stores them.
    unsafe_moves: Vec<u32>,
    next_unsafe_moves: Vec<u32>,
}

impl Replay {
    /// Room for at least `capacity` transitions of `agents` agents, with `streams` rewards
    /// each and, when `masks`, the `unsafe_moves` bits of each decision. No agents: an
    /// empty buffer, to be sized for an environment.
    pub fn new(capacity: usize, agents: usize, obs_len: usize, streams: usize, masks: bool) -> Self {
        let slots = capacity.div_ceil(agents.max(1)).max(2);
        Replay {
            agents,
            obs_len,
            slots,
            obs: vec![f16::ZERO; slots * agents * obs_len],
            unsafe_moves: vec![0; if masks { slots * agents } else { 0 }],
            actions: vec![0; slots * agents],
            rewards: vec![0.0; slots * agents * streams],
            streams,
            ended: vec![false; slots * agents],
            written: 0,
        }
    }

    /// One decision of every agent: what it saw (and which moves were unsafe, for a
    /// buffer that stores them), did and got (`streams` rewards each), and whether its
    /// episode ended.
    pub fn push(
        &mut self,
        obs: &[f32],
        unsafe_moves: Option<&[u32]>,
        actions: &[u32],
        rewards: &[f32],
        ended: &[bool],
    ) -> anyhow::Result<()> {
        let row = self.written % self.slots;
        let (n, l) = (self.agents, self.obs_len);
        for (o, &x) in self.obs[row * n * l..(row + 1) * n * l].iter_mut().zip(obs) {
            *o = f16::from_f32(x);
        }
        if !self.unsafe_moves.is_empty() {
            let bits = unsafe_moves.ok_or_else(|| anyhow::anyhow!("the replay stores move masks, but none came"))?;
            self.unsafe_moves[row * n..(row + 1) * n].copy_from_slice(bits);
        }
        self.actions[row * n..(row + 1) * n].copy_from_slice(actions);
        let h = self.streams;
        self.rewards[row * n * h..(row + 1) * n * h].copy_from_slice(rewards);
        self.ended[row * n..(row + 1) * n].copy_from_slice(ended);
        self.written += 1;
        Ok(())
    }

    /// Transitions that can be drawn (those of ended episodes among them).
    pub fn len(&self) -> usize {
        self.written.min(self.slots).saturating_sub(1) * self.agents
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A random usable transition: (row index of s, agent). `None` when all are unusable.
    fn draw(&self, rng: &mut Rng) -> Option<(usize, usize)> {
        let rows = self.written.min(self.slots).checked_sub(1)?;
        let oldest = self.written - rows - 1;
        for _ in 0..64 {
            let (r, a) = ((oldest + rng.below(rows)) % self.slots, rng.below(self.agents));
            if !self.ended[r * self.agents + a] {
                return Some((r, a));
            }
        }
        None
    }

    fn obs_into(&self, row: usize, agent: usize, out: &mut Vec<f32>) {
        let l = self.obs_len;
        let start = (row * self.agents + agent) * l;
        out.extend(self.obs[start..start + l].iter().map(|x| x.to_f32()));
    }

    /// `size` random usable transitions.
    fn batch(&self, size: usize, rng: &mut Rng) -> anyhow::Result<Batch> {
        let (l, h) = (self.obs_len, self.streams);
        let masks = if self.unsafe_moves.is_empty() { 0 } else { size };
        let mut b = Batch {
            obs: Vec::with_capacity(size * l),
            next: Vec::with_capacity(size * l),
            actions: Vec::with_capacity(size),
            rewards: Vec::with_capacity(size * h),
            unsafe_moves: Vec::with_capacity(masks),
            next_unsafe_moves: Vec::with_capacity(masks),
        };
        for _ in 0..size {
            let Some((row, agent)) = self.draw(rng) else {
                anyhow::bail!("the replay buffer holds only transitions that end an episode");
            };
            let next_row = (row + 1) % self.slots;
            self.obs_into(row, agent, &mut b.obs);
            self.obs_into(next_row, agent, &mut b.next);
            let (k, next_k) = (row * self.agents + agent, next_row * self.agents + agent);
            b.actions.push(self.actions[k]);
            b.rewards.extend_from_slice(&self.rewards[k * h..(k + 1) * h]);
            if masks > 0 {
                b.unsafe_moves.push(self.unsafe_moves[k]);
                b.next_unsafe_moves.push(self.unsafe_moves[next_k]);
            }
        }
        Ok(b)
    }
}

/// log π(·|s) from the actor's logits, with what [`mask_rows`] adds for the `unsafe_moves`
/// bits `bits` where the policy masks (`bits` empty: it does not), so that a masked
/// action's π is exactly 0 in f32 and its log π about −10⁹.
fn log_policy(logits: Tensor<2>, bits: &[u32]) -> Tensor<2> {
    if bits.is_empty() {
        return log_softmax(logits, 1);
    }
    let [b, na] = logits.dims();
    let mask = tensor2(&mask_rows(bits, na), b, na, &logits.device());
    log_softmax(logits + mask, 1)
}

/// The soft value Σₐ π(a|s)(Q(s, a) − α log π(a|s)) of each stream, `[batch, streams]`,
/// from `logp` `[batch, actions]`, `q` `[batch, streams, actions]` and α `[1, 1]`. A masked
/// action adds exactly nothing, nor any gradient: its π is 0 and what it multiplies is
/// finite (log π about −10⁹, α·10⁹ far inside f32's range, Q a network output), so
/// whatever Q the critics give an action that is never taken does not leak in.
fn soft_value(logp: Tensor<2>, q: Tensor<3>, alpha: Tensor<2>) -> Tensor<2> {
    let [b, h, na] = q.dims();
    let logp: Tensor<3> = logp.reshape([b, 1, na]);
    let soft = q - logp.clone() * alpha.reshape([1, 1, 1]);
    (logp.exp() * soft).sum_dim(2).reshape([b, h])
}

#[derive(Clone, Copy, Debug, Default)]
pub struct SacLosses {
    pub policy: f32,
    pub q: f32,
    pub entropy: f32,
    pub alpha: f32,
    pub updates: usize,
}

/// Loss sums kept on the device until a `run` is over, so that updates do not wait for
/// the host.
#[derive(Default)]
struct Sums {
    policy: Option<Tensor<1>>,
    q: Option<Tensor<1>>,
    entropy: Option<Tensor<1>>,
}

fn add(acc: &mut Option<Tensor<1>>, x: Tensor<1>) {
    *acc = Some(match acc.take() {
        Some(a) => a + x,
        None => x,
    });
}

pub struct Sac {
    pub hyper: SacHyper,
    pub network: NetworkConfig,
    /// γ of each Q stream: the extrinsic signal's, then the shaping's.
    pub gammas: Vec<f64>,
    pub reward_strength: f32,
    /// Goal-distance shaping, the second stream when on.
    pub shaping: Option<super::shaping::Shaping>,
    /// Training (autodiff) device copies.
    pub actor: ActorCritic,
    pub critics: TwinQ,
    pub temperature: Temperature,
    /// Inference-device targets.
    pub targets: TwinQ,
    pub actor_optim: Adam,
    pub critic_optim: Adam,
    pub alpha_optim: Adam,
    pub replay: Replay,
    pub rng: Rng,
    pub device: Device,
    /// Agent steps not yet paid for with updates.
    pub update_credit: f64,
}

impl Sac {
    pub fn new(
        hyper: SacHyper,
        network: NetworkConfig,
        gammas: Vec<f64>,
        shaping: Option<super::shaping::Shaping>,
        device: &Device,
        seed: u64,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(gammas.len() == 1 + shaping.is_some() as usize, "one γ per Q stream");
        anyhow::ensure!(
            !network.continuous,
            "SAC is implemented for discrete actions only; this scenario's actions are continuous"
        );
        anyhow::ensure!(network.memory_size == 0, "SAC with memory is not implemented");
        let train = device.clone().autodiff();
        let actor = ActorCritic::new(&network, &train)?;
        let mut rng = Rng::new(network.seed ^ 0x5ac);
        let streams = gammas.len();
        let critics = TwinQ {
            q1: QNet::new(&network, streams, &mut rng, &train),
            q2: QNet::new(&network, streams, &mut rng, &train),
        };
        let targets = critics.valid();
        let temperature = Temperature {
            log_alpha: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![hyper.init_entcoef.ln() as f32], [1]),
                &train,
            )),
        };
        Ok(Sac {
            // Sized for the environment at the first `run`.
            replay: Replay::new(0, 0, network.obs_len, streams, network.mask_unsafe_moves),
            hyper,
            network,
            gammas,
            reward_strength: 1.0,
            shaping,
            actor,
            critics,
            temperature,
            targets,
            actor_optim: Adam::new(AdamConfig::default()),
            critic_optim: Adam::new(AdamConfig::default()),
            alpha_optim: Adam::new(AdamConfig::default()),
            rng: Rng::new(seed ^ 0x5ac1),
            device: train,
            update_credit: 0.0,
        })
    }

    pub fn policy(&self) -> Policy {
        Policy::new(self.network.clone(), self.actor.clone())
    }

    /// Runs `steps` decisions of the environment, updating as the credit allows.
    pub fn run(
        &mut self,
        env: &mut dyn VecEnv,
        col: &mut Collector,
        steps: usize,
        progress: f64,
    ) -> anyhow::Result<SacLosses> {
        let lr = self.hyper.learning_rate_schedule.at(self.hyper.learning_rate, 1e-10, progress);
        let lifters = env.lifters();
        let n = env.factories() * lifters;
        if self.replay.agents != n {
            let (ol, h, masks) = (self.network.obs_len, self.gammas.len(), self.network.mask_unsafe_moves);
            self.replay = Replay::new(self.hyper.buffer_size, n, ol, h, masks);
        }
        let mut policy = self.policy();
        let mut sums = Sums::default();
        let mut updates = 0;
        let mut ended = vec![false; n];
        let h = self.gammas.len();
        let mut scaled = vec![0f32; n * h];
        let ol = self.network.obs_len;
        let mut obs = env.observations()?.to_vec();
        for _ in 0..steps {
            let masks = policy.unsafe_moves(env)?;
            let (d, _) = policy.act(&obs, masks.as_deref(), None, &mut self.rng, Mode::Sample, false)?;
            env.step(Actions::Discrete(&d.actions))?;
            let rewards = env.rewards()?.to_vec();
            let dones = env.dones()?.to_vec();
            let next = env.observations()?.to_vec();
            for a in 0..n {
                ended[a] = dones[a / lifters] != 0;
                scaled[a * h] = rewards[a] * self.reward_strength;
                if let Some(sh) = &self.shaping {
                    scaled[a * h + 1] = sh.reward(&obs[a * ol..(a + 1) * ol], &next[a * ol..(a + 1) * ol], ended[a]);
                }
                col.book(a, rewards[a], ended[a]);
            }
            self.replay.push(&obs, masks.as_deref(), &d.actions, &scaled, &ended)?;
            obs = next;
            col.stats.agent_steps += n as u64;
            self.update_credit += n as f64;
            let ready = self.replay.len() >= self.hyper.batch_size.max(self.hyper.buffer_init_steps as usize);
            let mut updated = false;
            while ready && self.update_credit >= self.hyper.steps_per_update {
                self.update_credit -= self.hyper.steps_per_update;
                self.update(lr, &mut sums)?;
                updates += 1;
                updated = true;
            }
            if !ready {
                // Before learning starts, credit does not pile up into a burst of updates.
                self.update_credit = 0.0;
            }
            if updated {
                policy = self.policy();
            }
        }
        let delivered = bricks_delivered(env)?;
        col.stats.delivered += delivered.saturating_sub(col.delivered_before());
        col.set_delivered_before(delivered);
        let mean = |acc: Option<Tensor<1>>| -> anyhow::Result<f32> {
            Ok(acc.map(scalar).transpose()?.map_or(f32::NAN, |x| x / updates as f32))
        };
        Ok(SacLosses {
            policy: mean(sums.policy)?,
            q: mean(sums.q)?,
            entropy: mean(sums.entropy)?,
            alpha: scalar(self.temperature.log_alpha.val().inner().exp())?,
            updates,
        })
    }

    /// One gradient update of the critics, the actor and the temperature; its losses join
    /// `sums` without a readback.
    fn update(&mut self, lr: f64, sums: &mut Sums) -> anyhow::Result<()> {
        let b = self.hyper.batch_size;
        let ol = self.network.obs_len;
        let na = self.network.action_dim;
        let h = self.gammas.len();
        let batch = self.replay.batch(b, &mut self.rng)?;
        let dev = &self.device;
        let inner = dev.clone().inner();
        let alpha = self.temperature.log_alpha.val().inner().exp().reshape([1, 1]);

        // Critics, every stream at once as [batch, stream, action].
        let streams = |q: Tensor<2>| -> Tensor<3> { q.reshape([b, h, na]) };
        let x_next = tensor2(&batch.next, b, ol, &inner);
        let actor_inf = self.actor.valid();
        let logp_next = log_policy(actor_inf.policy_out(x_next.clone(), None).0, &batch.next_unsafe_moves);
        let q_next = streams(self.targets.q1.forward(x_next.clone()).min_pair(self.targets.q2.forward(x_next)));
        let v_next = soft_value(logp_next, q_next, alpha.clone());
        let gammas: Vec<f32> = self.gammas.iter().map(|&g| g as f32).collect();
        let y = tensor2(&batch.rewards, b, h, &inner) + v_next * tensor2(&gammas, 1, h, &inner);
        let y = Tensor::from_inner(y);
        let x = tensor2(&batch.obs, b, ol, dev);
        let a: Tensor<3> = tensor2(&one_hot(&batch.actions, na), b, na, dev).reshape([b, 1, na]);
        let taken = |q: Tensor<2>| -> Tensor<2> { (streams(q) * a.clone()).sum_dim(2).reshape([b, h]) };
        let q1 = taken(self.critics.q1.forward(x.clone()));
        let q2 = taken(self.critics.q2.forward(x.clone()));
        let q_loss = ((q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean()).mul_scalar(0.5);
        let grads = q_loss.backward();
        self.critics = self.critic_optim.step(lr, self.critics.clone(), grads);

        // Actor, against the updated critics (detached), their streams averaged as ML-Agents:
        // the loss Σₐ π(α log π − Q) is minus the soft value.
        let q_min = self.critics.q1.forward(x.clone()).min_pair(self.critics.q2.forward(x.clone()));
        let q_min: Tensor<3> = streams(q_min).mean_dim(1);
        let q_min = Tensor::from_inner(q_min.detach().inner());
        let logp = log_policy(self.actor.policy_out(x, None).0, &batch.unsafe_moves);
        let p = logp.clone().exp();
        let policy_loss = -soft_value(logp.clone(), q_min, Tensor::from_inner(alpha)).mean();
        let entropy = -(p.clone() * logp.clone()).sum_dim(1).mean();
        let grads = policy_loss.backward();
        self.actor = self.actor_optim.step(lr, self.actor.clone(), grads);

        // Temperature: raise α when the entropy is below target, lower it above. The target
        // is ML-Agents' 0.2 · log |A| whatever the masks, as ML-Agents keeps it: a state
        // with one allowed move has no entropy to give and pulls α up a little.
        let target = TARGET_ENTROPY_SCALE * (na as f64).ln();
        let deficit =
            Tensor::from_inner((p.detach().inner() * logp.detach().inner().add_scalar(target)).sum_dim(1).mean());
        let alpha_loss = -(self.temperature.log_alpha.val() * deficit).mean();
        let grads = alpha_loss.backward();
        self.temperature = self.alpha_optim.step(lr, self.temperature.clone(), grads);

        let online = self.critics.valid();
        self.targets = polyak(std::mem::replace(&mut self.targets, online.clone()), &online, self.hyper.tau);
        add(&mut sums.policy, policy_loss.detach().inner());
        add(&mut sums.q, q_loss.detach().inner());
        add(&mut sums.entropy, entropy.detach().inner());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::device::{DEFAULT_CPU, cpu_device};
    use crate::learn::nn::model::masked_actions;
    use crate::learn::nn::tensor::to_vec;

    /// A row's s′ is the next row of the same agent, ring wrap included, and the masks a
    /// transition draws are those of its s and its s′.
    #[test]
    fn a_drawn_transition_carries_the_masks_of_its_state_and_of_the_next() {
        let (agents, ol) = (3, 2);
        let mut replay = Replay::new(12, agents, ol, 1, true);
        // Each decision of each agent has its own id, seen as its first observation float.
        let bits = |id: usize| (id * 7 % 16) as u32;
        for row in 0..10 {
            let ids: Vec<usize> = (row * agents..(row + 1) * agents).collect();
            let obs: Vec<f32> = ids.iter().flat_map(|&id| [id as f32, 0.0]).collect();
            let masks: Vec<u32> = ids.iter().map(|&id| bits(id)).collect();
            replay.push(&obs, Some(masks.as_slice()), &[0; 3], &[0.0; 3], &[false; 3]).unwrap();
        }
        let b = replay.batch(200, &mut Rng::new(1)).unwrap();
        let kept = 6 * agents..9 * agents;
        for r in 0..200 {
            let (s, next) = (b.obs[r * ol] as usize, b.next[r * ol] as usize);
            assert!(kept.contains(&s) && next == s + agents, "transition {s} → {next}");
            assert_eq!((b.unsafe_moves[r], b.next_unsafe_moves[r]), (bits(s), bits(next)), "transition {s}");
        }
        assert!(replay.push(&[0.0; 6], None, &[0; 3], &[0.0; 3], &[false; 3]).is_err(), "a decision without masks");
    }

    /// Σₐ π(a|s)(Q − α log π) over the allowed actions only: the value, and the policy
    /// loss's gradient through it, are the same whatever Q a masked action has, and a row
    /// with every move unsafe masks nothing.
    #[test]
    fn the_soft_value_ignores_the_q_of_masked_actions() {
        let dev = cpu_device(DEFAULT_CPU).autodiff();
        let (b, na, alpha) = (3, 4, 0.2f32);
        let raw: Vec<f32> = (0..b * na).map(|i| (i as f32 * 0.7).sin()).collect();
        let bits = [0b0100, 0b1011, 0b1111];
        let masked = |r: usize, a: usize| masked_actions(bits[r], na) >> a & 1 != 0;
        let q_of = |q_masked: f32| -> Vec<f32> {
            (0..b * na).map(|i| if masked(i / na, i % na) { q_masked } else { (i as f32 * 0.3).cos() }).collect()
        };
        let run = |q_masked: f32, masks: &[u32]| {
            let logits = tensor2(&raw, b, na, &dev).require_grad();
            let q = tensor2(&q_of(q_masked), b, na, &dev).reshape([b, 1, na]);
            let v = soft_value(log_policy(logits.clone(), masks), q, tensor2(&[alpha], 1, 1, &dev));
            let grads = (-v.clone().mean()).backward();
            (to_vec(v.inner()).unwrap(), to_vec(logits.grad(&grads).unwrap()).unwrap())
        };
        let (value, grad) = run(0.0, &bits);
        for r in 0..b {
            let allowed: Vec<usize> = (0..na).filter(|&a| !masked(r, a)).collect();
            let z: f32 = allowed.iter().map(|&a| raw[r * na + a].exp()).sum();
            let expected: f32 = allowed
                .iter()
                .map(|&a| {
                    let p = raw[r * na + a].exp() / z;
                    p * (q_of(0.0)[r * na + a] - alpha * p.ln())
                })
                .sum();
            assert!((value[r] - expected).abs() < 1e-5, "row {r}: {} vs {expected}", value[r]);
            for a in (0..na).filter(|&a| masked(r, a)) {
                assert_eq!(grad[r * na + a], 0.0, "row {r}: gradient into masked action {a}");
            }
        }
        for q_masked in [1e30, -1e30, 1e6] {
            assert_eq!(run(q_masked, &bits), (value.clone(), grad.clone()), "masked actions' Q {q_masked}");
        }
        assert_ne!(run(1e6, &[]).0, run(0.0, &[]).0, "unmasked, the same Q moves the value");
    }

    /// SAC with masks on eight one-bay factories, updating once a decision from its third
    /// on: no collected decision takes a move that was masked for it, while many had one.
    #[test]
    fn sac_with_masks_never_samples_a_masked_move() {
        use crate::sim::vecenv::CpuVecEnv;
        let s = crate::learn::train::testbed::one_bay(30);
        let network = NetworkConfig::new(s.obs_len(), s.action_dim())
            .with_hidden_units(16)
            .with_mask_unsafe_moves(true)
            .with_seed(2);
        let hyper = SacHyper {
            batch_size: 16,
            buffer_size: 4096,
            learning_rate: 1e-3,
            learning_rate_schedule: crate::learn::algo::schedule::Schedule::Constant,
            buffer_init_steps: 0,
            tau: 0.01,
            steps_per_update: 8.0,
            init_entcoef: 0.5,
            reward_signal_steps_per_update: 8.0,
        };
        let mut sac = Sac::new(hyper, network, vec![0.99], None, &cpu_device(DEFAULT_CPU), 3).unwrap();
        let mut env = CpuVecEnv::new(&s, 8).unwrap();
        let mut col = Collector::new(&sac.policy(), &mut env).unwrap();
        let losses = sac.run(&mut env, &mut col, 120, 0.0).unwrap();
        assert!(losses.updates > 0 && losses.policy.is_finite() && losses.q.is_finite(), "{losses:?}");
        let r = &sac.replay;
        assert!(r.written * r.agents == 960 && r.written <= r.slots, "every decision is still in the buffer");
        let na = s.action_dim();
        let mut masked_decisions = 0;
        for (i, (&a, &bits)) in r.actions.iter().zip(&r.unsafe_moves).enumerate().take(960) {
            let masked = masked_actions(bits, na);
            assert_eq!(masked >> a & 1, 0, "decision {i} took masked move {a} (mask {masked:04b})");
            masked_decisions += (masked != 0) as usize;
        }
        // A policy that ignored the masks would take a masked move among these almost surely.
        assert!(masked_decisions >= 100, "only {masked_decisions} decisions had a masked move");
    }
}
