//! ML-Agents' curiosity reward signal (Pathak et al.'s intrinsic curiosity module): an
//! encoder φ of the observation, an inverse model that tells the action from (φ(s), φ(s′))
//! and a forward model that predicts φ(s′) from (φ(s), a). The reward is the forward
//! model's surprise, min(½‖φ(s′) − φ̂(s′)‖², 1/strength) × strength, so at most 1 per
//! decision; it is 0 until the module has been trained once. Loss, as ML-Agents:
//! 10 · (0.2 · forward + 0.8 · inverse); the encoder is trained by both, the target
//! encoding not detached. Two Swish layers of `encoding_size` encode; the two models have
//! a hidden layer of 256.
//!
//! Transitions that end an episode are left out (reward 0, no loss): the simulator resets
//! a factory inside that decision, so the observation after it is of a new episode.

use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::model::linear;
use crate::learn::nn::rand::Rng;
use crate::learn::nn::swish::swish;
use crate::learn::nn::tensor::{scalar, tensor1, tensor2, to_vec};
use crate::learn::rollout::Rollout;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;

const MODEL_HIDDEN: usize = 256;
const FORWARD_WEIGHT: f64 = 0.2;
const LOSS_SCALE: f64 = 10.0;

#[derive(Module, Debug)]
pub struct Icm {
    pub enc1: Linear,
    pub enc2: Linear,
    pub inv1: Linear,
    pub inv_out: Linear,
    pub fwd1: Linear,
    pub fwd_out: Linear,
}

impl Icm {
    pub fn new(obs_len: usize, action_dim: usize, encoding: usize, seed: u64, device: &Device) -> Self {
        let mut rng = Rng::new(seed ^ 0xc0c0);
        Icm {
            enc1: linear(obs_len, encoding, 1.0, &mut rng, device),
            enc2: linear(encoding, encoding, 1.0, &mut rng, device),
            inv1: linear(2 * encoding, MODEL_HIDDEN, 1.0, &mut rng, device),
            inv_out: linear(MODEL_HIDDEN, action_dim, 1.0, &mut rng, device),
            fwd1: linear(encoding + action_dim, MODEL_HIDDEN, 1.0, &mut rng, device),
            fwd_out: linear(MODEL_HIDDEN, encoding, 1.0, &mut rng, device),
        }
    }

    fn encode(&self, x: Tensor<2>) -> Tensor<2> {
        swish(self.enc2.forward(swish(self.enc1.forward(x))))
    }

    /// (½‖φ(s′) − φ̂(s′)‖² per row `[B]`, the inverse model's action output `[B, A]`).
    fn surprise_and_inverse(&self, s: Tensor<2>, next: Tensor<2>, action: Tensor<2>) -> (Tensor<1>, Tensor<2>) {
        let (e, e2) = (self.encode(s), self.encode(next));
        let predicted = self.fwd_out.forward(swish(self.fwd1.forward(Tensor::cat(vec![e.clone(), action], 1))));
        let surprise = (e2.clone() - predicted).powi_scalar(2).sum_dim(1).mul_scalar(0.5).squeeze_dim(1);
        let inverse = self.inv_out.forward(swish(self.inv1.forward(Tensor::cat(vec![e, e2], 1))));
        (surprise, inverse)
    }
}

pub struct Curiosity {
    pub strength: f64,
    pub learning_rate: f64,
    /// On the training (autodiff) device.
    pub model: Icm,
    pub optim: Adam,
    pub rng: Rng,
    pub device: Device,
    trained: bool,
}

/// The rows of rollout samples `idx`: observations, next observations, action rows, and
/// 1 where the transition stays inside an episode.
fn rows(ro: &Rollout, idx: &[usize]) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
    let ol = ro.obs_len;
    let (mut s, mut next) = (Vec::with_capacity(idx.len() * ol), Vec::with_capacity(idx.len() * ol));
    for &i in idx {
        s.extend_from_slice(&ro.obs[i * ol..(i + 1) * ol]);
        next.extend_from_slice(ro.next_obs(i));
    }
    let mut actions = vec![];
    ro.action_rows(idx, &mut actions);
    let inside = idx.iter().map(|&i| if ro.dones[i] { 0.0 } else { 1.0 }).collect();
    (s, next, actions, inside)
}

impl Curiosity {
    pub fn new(
        obs_len: usize,
        action_dim: usize,
        strength: f64,
        learning_rate: f64,
        encoding: usize,
        seed: u64,
        device: &Device,
    ) -> Self {
        let train_device = device.clone().autodiff();
        Curiosity {
            model: Icm::new(obs_len, action_dim, encoding, seed, &train_device),
            strength,
            learning_rate,
            optim: Adam::new(AdamConfig::default()),
            rng: Rng::new(seed ^ 0xc0c1),
            device: train_device,
            trained: false,
        }
    }

    /// As after a first update (a restored module has been trained).
    pub fn mark_trained(&mut self) {
        self.trained = true;
    }

    /// The curiosity reward of every step of the rollout, written into reward column `head`.
    pub fn add_rewards(&self, ro: &mut Rollout, head: usize) -> anyhow::Result<()> {
        if !self.trained {
            return Ok(());
        }
        let model = self.model.valid();
        let device = self.device.clone().inner();
        let (len, ol, ad) = (ro.steps * ro.agents, ro.obs_len, ro.action_dim);
        for start in (0..len).step_by(4096) {
            let idx: Vec<usize> = (start..(start + 4096).min(len)).collect();
            let (s, next, actions, inside) = rows(ro, &idx);
            let b = idx.len();
            let (surprise, _) = model.surprise_and_inverse(
                tensor2(&s, b, ol, &device),
                tensor2(&next, b, ol, &device),
                tensor2(&actions, b, ad, &device),
            );
            let surprise = to_vec(surprise)?;
            for (k, &i) in idx.iter().enumerate() {
                let r = surprise[k].min((1.0 / self.strength) as f32) * self.strength as f32 * inside[k];
                ro.rewards[i * ro.heads + head] = r;
            }
        }
        Ok(())
    }

    /// `num_epoch` passes over the rollout in minibatches of `batch_size`; the mean loss.
    pub fn update(&mut self, ro: &Rollout, batch_size: usize, num_epoch: usize) -> anyhow::Result<f32> {
        let len = ro.steps * ro.agents;
        let b = batch_size.min(len).max(1);
        let (ol, ad) = (ro.obs_len, ro.action_dim);
        let mut total = None::<Tensor<1>>;
        let mut count = 0;
        for _ in 0..num_epoch {
            let order = self.rng.permutation(len);
            for idx in order.chunks_exact(b) {
                let (s, next, actions, inside) = rows(ro, idx);
                let d = &self.device;
                let a = tensor2(&actions, b, ad, d);
                let (surprise, inverse) =
                    self.model.surprise_and_inverse(tensor2(&s, b, ol, d), tensor2(&next, b, ol, d), a.clone());
                let inside = tensor1(&inside, d);
                let kept = inside.clone().sum().add_scalar(1e-6);
                let forward = (surprise * inside.clone()).sum() / kept.clone();
                let inverse = if ro.continuous {
                    (inverse - a).powi_scalar(2).sum_dim(1).squeeze_dim(1)
                } else {
                    -(log_softmax(inverse, 1) * a).sum_dim(1).squeeze_dim(1)
                };
                let inverse = (inverse * inside).sum() / kept;
                let loss = (forward.mul_scalar(FORWARD_WEIGHT) + inverse.mul_scalar(1.0 - FORWARD_WEIGHT))
                    .mul_scalar(LOSS_SCALE);
                let grads = loss.backward();
                self.model = self.optim.step(self.learning_rate, self.model.clone(), grads);
                total = Some(match total {
                    Some(t) => t + loss.detach().inner(),
                    None => loss.detach().inner(),
                });
                count += 1;
            }
        }
        self.trained = true;
        Ok(total.map(scalar).transpose()?.unwrap_or(f32::NAN) / count.max(1) as f32)
    }
}
