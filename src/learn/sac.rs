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
//! - a replay buffer of `buffer_size` transitions ([`Replay`], compact); one gradient
//!   update per `steps_per_update` agent decisions once the buffer holds
//!   `max(batch_size, buffer_init_steps)` transitions, with no readback until the end of
//!   a [`Sac::run`].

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
use burn::tensor::f16;

pub const TARGET_ENTROPY_SCALE: f64 = 0.2;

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
    actions: Vec<u32>,
    /// `streams` per transition.
    rewards: Vec<f32>,
    streams: usize,
    ended: Vec<bool>,
    /// Decisions written so far.
    written: usize,
}

impl Replay {
    /// Room for at least `capacity` transitions of `agents` agents, with `streams` rewards
    /// each.
    pub fn new(capacity: usize, agents: usize, obs_len: usize, streams: usize) -> Self {
        let slots = capacity.div_ceil(agents).max(2);
        Replay {
            agents,
            obs_len,
            slots,
            obs: vec![f16::ZERO; slots * agents * obs_len],
            actions: vec![0; slots * agents],
            rewards: vec![0.0; slots * agents * streams],
            streams,
            ended: vec![false; slots * agents],
            written: 0,
        }
    }

    /// One decision of every agent: what it saw, did and got (`streams` rewards each), and
    /// whether its episode ended.
    pub fn push(&mut self, obs: &[f32], actions: &[u32], rewards: &[f32], ended: &[bool]) {
        let row = self.written % self.slots;
        let (n, l) = (self.agents, self.obs_len);
        for (o, &x) in self.obs[row * n * l..(row + 1) * n * l].iter_mut().zip(obs) {
            *o = f16::from_f32(x);
        }
        self.actions[row * n..(row + 1) * n].copy_from_slice(actions);
        let h = self.streams;
        self.rewards[row * n * h..(row + 1) * n * h].copy_from_slice(rewards);
        self.ended[row * n..(row + 1) * n].copy_from_slice(ended);
        self.written += 1;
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
            replay: Replay::new(2, 1, network.obs_len, streams),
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
            self.replay = Replay::new(self.hyper.buffer_size, n, self.network.obs_len, self.gammas.len());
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
            let (d, _) = policy.act(&obs, None, None, &mut self.rng, Mode::Sample, false)?;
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
            self.replay.push(&obs, &d.actions, &scaled, &ended);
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
        let delivered = super::ppo::bricks_delivered(env)?;
        col.stats.delivered += delivered.saturating_sub(col.delivered_before());
        col.set_delivered_before(delivered);
        let mean = |acc: Option<Tensor<1>>| -> anyhow::Result<f32> {
            Ok(acc.map(super::scalar).transpose()?.map_or(f32::NAN, |x| x / updates as f32))
        };
        Ok(SacLosses {
            policy: mean(sums.policy)?,
            q: mean(sums.q)?,
            entropy: mean(sums.entropy)?,
            alpha: super::scalar(self.temperature.log_alpha.val().inner().exp())?,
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
        let mut obs = Vec::with_capacity(b * ol);
        let mut next = Vec::with_capacity(b * ol);
        let mut onehot = vec![0f32; b * na];
        let mut rew = Vec::with_capacity(b * h);
        for r in 0..b {
            let Some((row, agent)) = self.replay.draw(&mut self.rng) else {
                anyhow::bail!("the replay buffer holds only transitions that end an episode");
            };
            self.replay.obs_into(row, agent, &mut obs);
            self.replay.obs_into((row + 1) % self.replay.slots, agent, &mut next);
            let k = row * self.replay.agents + agent;
            onehot[r * na + self.replay.actions[k] as usize] = 1.0;
            rew.extend_from_slice(&self.replay.rewards[k * h..(k + 1) * h]);
        }
        let dev = &self.device;
        let inner = dev.clone().inner();
        let alpha = self.temperature.log_alpha.val().inner().exp().reshape([1, 1]);

        // Critics, every stream at once as [batch, stream, action].
        let streams = |q: Tensor<2>| -> Tensor<3> { q.reshape([b, h, na]) };
        let x_next = tensor2(&next, b, ol, &inner);
        let actor_inf = self.actor.valid();
        let logp_next: Tensor<3> = log_softmax(actor_inf.policy_out(x_next.clone(), None).0, 1).reshape([b, 1, na]);
        let q_next = streams(self.targets.q1.forward(x_next.clone()).min_pair(self.targets.q2.forward(x_next)));
        let soft = q_next - logp_next.clone() * alpha.clone().reshape([1, 1, 1]);
        let v_next: Tensor<2> = (logp_next.exp() * soft).sum_dim(2).reshape([b, h]);
        let gammas: Vec<f32> = self.gammas.iter().map(|&g| g as f32).collect();
        let y = tensor2(&rew, b, h, &inner) + v_next * tensor2(&gammas, 1, h, &inner);
        let y = Tensor::from_inner(y);
        let x = tensor2(&obs, b, ol, dev);
        let a: Tensor<3> = tensor2(&onehot, b, na, dev).reshape([b, 1, na]);
        let taken = |q: Tensor<2>| -> Tensor<2> { (streams(q) * a.clone()).sum_dim(2).reshape([b, h]) };
        let q1 = taken(self.critics.q1.forward(x.clone()));
        let q2 = taken(self.critics.q2.forward(x.clone()));
        let q_loss = ((q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean()).mul_scalar(0.5);
        let grads = q_loss.backward();
        self.critics = self.critic_optim.step(lr, self.critics.clone(), grads);

        // Actor, against the updated critics (detached), their streams averaged as ML-Agents.
        let q_min = self.critics.q1.forward(x.clone()).min_pair(self.critics.q2.forward(x.clone()));
        let q_min: Tensor<2> = streams(q_min).mean_dim(1).reshape([b, na]);
        let q_min = Tensor::from_inner(q_min.detach().inner());
        let logp = log_softmax(self.actor.policy_out(x, None).0, 1);
        let p = logp.clone().exp();
        let policy_loss = (p.clone() * (logp.clone() * Tensor::from_inner(alpha) - q_min)).sum_dim(1).mean();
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

        let online = self.critics.valid();
        self.targets = polyak(std::mem::replace(&mut self.targets, online.clone()), &online, self.hyper.tau);
        add(&mut sums.policy, policy_loss.detach().inner());
        add(&mut sums.q, q_loss.detach().inner());
        add(&mut sums.entropy, entropy.detach().inner());
        Ok(())
    }
}
