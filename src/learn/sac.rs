//! Soft Actor-Critic for discrete actions (ML-Agents' SAC), one file:
//!
//! - a categorical policy π(·|s) (the actor half of [`ActorCritic`]) and twin Q networks
//!   that output Q(s, ·) for every action at once, with Polyak-averaged targets (τ);
//! - target y = r + γ Σₐ′ π(a′|s′) (min Q̄₁,₂(s′, a′) − α log π(a′|s′)); every episode end
//!   here is a time-out, so the target always bootstraps, and the transition whose next
//!   observation was replaced by the factory's reset is not stored;
//! - policy loss Σₐ π(a|s)(α log π(a|s) − min Q₁,₂(s, a));
//! - automatic temperature: log α is trained so that the policy's entropy tracks
//!   0.2 · log |A| (ML-Agents' discrete target-entropy scale);
//! - a replay buffer of `buffer_size` transitions; one gradient update per
//!   `steps_per_update` agent steps once the buffer holds `max(batch_size,
//!   buffer_init_steps)` transitions.

use super::adam::{Adam, AdamConfig};
use super::config::SacHyper;
use super::model::{ActorCritic, NetworkConfig, Trunk, linear};
use super::policy::{Mode, Policy};
use super::ppo::Collector;
use super::rand::Rng;
use super::tensor2;
use crate::sim::vecenv::{Actions, VecEnv};
use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;

pub const TARGET_ENTROPY_SCALE: f64 = 0.2;

/// Q(s, ·): an MLP trunk and one output per action.
#[derive(Module, Debug)]
pub struct QNet {
    pub trunk: Trunk,
    pub head: Linear,
}

impl QNet {
    fn new(c: &NetworkConfig, rng: &mut Rng, device: &Device) -> Self {
        let c = NetworkConfig { memory_size: 0, ..c.clone() };
        QNet { trunk: Trunk::new(&c, rng, device), head: linear(c.hidden_units, c.action_dim, 1.0, rng, device) }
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

/// Transitions (s, a, r, s′) in a ring.
pub struct Replay {
    pub capacity: usize,
    pub obs_len: usize,
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    pub len: usize,
    pub next: usize,
}

impl Replay {
    pub fn new(capacity: usize, obs_len: usize) -> Self {
        Replay {
            capacity,
            obs_len,
            obs: vec![0.0; capacity * obs_len],
            next_obs: vec![0.0; capacity * obs_len],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            len: 0,
            next: 0,
        }
    }
    pub fn push(&mut self, obs: &[f32], action: u32, reward: f32, next_obs: &[f32]) {
        let (i, l) = (self.next, self.obs_len);
        self.obs[i * l..(i + 1) * l].copy_from_slice(obs);
        self.next_obs[i * l..(i + 1) * l].copy_from_slice(next_obs);
        self.actions[i] = action;
        self.rewards[i] = reward;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }
}

#[derive(Clone, Copy, Debug, Default)]
pub struct SacLosses {
    pub policy: f32,
    pub q: f32,
    pub entropy: f32,
    pub alpha: f32,
    pub updates: usize,
}

pub struct Sac {
    pub hyper: SacHyper,
    pub network: NetworkConfig,
    pub gamma: f64,
    pub reward_strength: f32,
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
        gamma: f64,
        device: &Device,
        seed: u64,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            !network.continuous,
            "SAC is implemented for discrete actions only; this scenario's actions are continuous"
        );
        anyhow::ensure!(network.memory_size == 0, "SAC with memory is not implemented");
        let train = device.clone().autodiff();
        let actor = ActorCritic::new(&network, &train)?;
        let mut rng = Rng::new(network.seed ^ 0x5ac);
        let critics = TwinQ { q1: QNet::new(&network, &mut rng, &train), q2: QNet::new(&network, &mut rng, &train) };
        let targets = critics.valid();
        let temperature = Temperature {
            log_alpha: Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![hyper.init_entcoef.ln() as f32], [1]),
                &train,
            )),
        };
        Ok(Sac {
            replay: Replay::new(hyper.buffer_size, network.obs_len),
            hyper,
            network,
            gamma,
            reward_strength: 1.0,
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

    /// Runs `steps` environment steps, updating as the credit allows.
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
        let ol = self.network.obs_len;
        let mut policy = self.policy();
        let mut acc = SacLosses::default();
        for _ in 0..steps {
            let obs = env.observations()?.to_vec();
            let (d, _) = policy.act(&obs, None, &mut self.rng, Mode::Sample, false)?;
            env.step(Actions::Discrete(&d.actions))?;
            let rewards = env.rewards()?.to_vec();
            let dones = env.dones()?;
            let next = env.observations()?.to_vec();
            for a in 0..n {
                let ended = dones[a / lifters] != 0;
                if !ended {
                    self.replay.push(
                        &obs[a * ol..(a + 1) * ol],
                        d.actions[a],
                        rewards[a] * self.reward_strength,
                        &next[a * ol..(a + 1) * ol],
                    );
                }
                col.book(a, rewards[a], ended);
            }
            col.stats.agent_steps += n as u64;
            self.update_credit += n as f64;
            let ready = self.replay.len >= self.hyper.batch_size.max(self.hyper.buffer_init_steps as usize);
            let mut updated = false;
            while ready && self.update_credit >= self.hyper.steps_per_update {
                self.update_credit -= self.hyper.steps_per_update;
                let l = self.update(lr)?;
                acc.policy += l.policy;
                acc.q += l.q;
                acc.entropy += l.entropy;
                acc.alpha = l.alpha;
                acc.updates += 1;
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
        let delivered = super::ppo::bricks_delivered(env)?;
        col.stats.delivered += delivered.saturating_sub(col.delivered_before());
        col.set_delivered_before(delivered);
        if acc.updates > 0 {
            let k = acc.updates as f32;
            acc.policy /= k;
            acc.q /= k;
            acc.entropy /= k;
        } else {
            acc.policy = f32::NAN;
            acc.q = f32::NAN;
            acc.entropy = f32::NAN;
        }
        Ok(acc)
    }

    /// One gradient update of the critics, the actor and the temperature.
    pub fn update(&mut self, lr: f64) -> anyhow::Result<SacLosses> {
        let b = self.hyper.batch_size;
        let ol = self.network.obs_len;
        let na = self.network.action_dim;
        let mut obs = Vec::with_capacity(b * ol);
        let mut next = Vec::with_capacity(b * ol);
        let mut onehot = vec![0f32; b * na];
        let mut rew = Vec::with_capacity(b);
        for r in 0..b {
            let i = self.rng.below(self.replay.len);
            obs.extend_from_slice(&self.replay.obs[i * ol..(i + 1) * ol]);
            next.extend_from_slice(&self.replay.next_obs[i * ol..(i + 1) * ol]);
            onehot[r * na + self.replay.actions[i] as usize] = 1.0;
            rew.push(self.replay.rewards[i]);
        }
        let dev = &self.device;
        let inner = dev.clone().inner();
        let alpha = self.temperature.log_alpha.val().inner().exp();
        let alpha_v = super::scalar(alpha.clone())?;

        // Critics.
        let x_next = tensor2(&next, b, ol, &inner);
        let actor_inf = self.actor.valid();
        let logp_next = log_softmax(actor_inf.policy_out(x_next.clone(), None).0, 1);
        let q_next = self.targets.q1.forward(x_next.clone()).min_pair(self.targets.q2.forward(x_next));
        let v_next = (logp_next.clone().exp() * (q_next - logp_next.mul_scalar(alpha_v))).sum_dim(1);
        let y = tensor2(&rew, b, 1, &inner) + v_next.mul_scalar(self.gamma);
        let y = Tensor::from_inner(y);
        let x = tensor2(&obs, b, ol, dev);
        let a = tensor2(&onehot, b, na, dev);
        let q1 = (self.critics.q1.forward(x.clone()) * a.clone()).sum_dim(1);
        let q2 = (self.critics.q2.forward(x.clone()) * a).sum_dim(1);
        let q_loss = ((q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean()).mul_scalar(0.5);
        let grads = q_loss.backward();
        self.critics = self.critic_optim.step(lr, self.critics.clone(), grads);

        // Actor, against the updated critics (detached).
        let q_min = Tensor::from_inner(
            self.critics.q1.forward(x.clone()).min_pair(self.critics.q2.forward(x.clone())).detach().inner(),
        );
        let logp = log_softmax(self.actor.policy_out(x, None).0, 1);
        let p = logp.clone().exp();
        let policy_loss = (p.clone() * (logp.clone().mul_scalar(alpha_v) - q_min)).sum_dim(1).mean();
        let entropy = -(p.clone() * logp.clone()).sum_dim(1).mean();
        let grads = policy_loss.backward();
        self.actor = self.actor_optim.step(lr, self.actor.clone(), grads);

        // Temperature: raise α when the entropy is below target, lower it above.
        let target = TARGET_ENTROPY_SCALE * (na as f64).ln();
        let deficit =
            Tensor::from_inner((p.detach().inner() * logp.detach().inner().add_scalar(target)).sum_dim(1).mean());
        let alpha_loss = -(self.temperature.log_alpha.val() * deficit).mean();
        let grads = alpha_loss.backward();
        self.temperature = self.alpha_optim.step(lr, self.temperature.clone(), grads);

        self.targets =
            polyak(std::mem::replace(&mut self.targets, self.critics.valid()), &self.critics.valid(), self.hyper.tau);
        Ok(SacLosses {
            policy: super::scalar(policy_loss.detach().inner())?,
            q: super::scalar(q_loss.detach().inner())?,
            entropy: super::scalar(entropy.detach().inner())?,
            alpha: alpha_v,
            updates: 1,
        })
    }
}
