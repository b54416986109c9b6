//! Behavioural cloning (ML-Agents' BC module): after each PPO update, its own optimizer
//! steps the policy towards the demonstrator's actions — cross-entropy for discrete
//! actions, mean squared error of the Gaussian mean for continuous ones. As in ML-Agents,
//! `strength` scales BC's learning rate (the policy's × strength), which anneals linearly
//! to zero over `steps` agent steps (constant when `steps` is 0).

use super::adam::{Adam, AdamConfig};
use super::demos::Demos;
use super::model::ActorCritic;
use super::rand::Rng;
use super::tensor2;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use std::sync::Arc;

pub struct Bc {
    pub demos: Arc<Demos>,
    pub base_lr: f64,
    /// Agent steps over which the learning rate anneals (0: constant).
    pub anneal_steps: u64,
    pub batch_size: usize,
    pub num_epoch: usize,
    pub samples_per_update: usize,
    /// Steps per sequence for a recurrent policy (1 otherwise).
    pub sequence_length: usize,
    pub optim: Adam,
    pub rng: Rng,
}

impl Bc {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        demos: Arc<Demos>,
        policy_lr: f64,
        strength: f64,
        anneal_steps: u64,
        batch_size: usize,
        num_epoch: usize,
        samples_per_update: usize,
        sequence_length: usize,
        seed: u64,
    ) -> Self {
        Bc {
            demos,
            base_lr: policy_lr * strength,
            anneal_steps,
            batch_size,
            num_epoch,
            samples_per_update,
            sequence_length,
            optim: Adam::new(AdamConfig::default()),
            rng: Rng::new(seed ^ 0xbc),
        }
    }

    pub fn learning_rate(&self, agent_steps: u64) -> f64 {
        if self.anneal_steps == 0 {
            return self.base_lr;
        }
        (self.base_lr * (1.0 - agent_steps as f64 / self.anneal_steps as f64)).max(0.0)
    }

    /// One BC update; returns the model and the mean loss. Skipped (loss NaN-free 0
    /// steps) once the learning rate has annealed to zero.
    pub fn update(&mut self, mut model: ActorCritic, agent_steps: u64) -> anyhow::Result<(ActorCritic, Option<f32>)> {
        let lr = self.learning_rate(agent_steps);
        if lr <= 0.0 {
            return Ok((model, None));
        }
        let d = self.demos.clone();
        let device = model.policy_head.weight.val().device();
        let len = self.sequence_length.min(d.steps).max(1);
        let seqs_per_batch = (self.batch_size / len).max(1);
        let batches = (self.samples_per_update / (seqs_per_batch * len)).max(1);
        let trajectories = d.episodes * d.lifters;
        let mut total = None::<Tensor<1>>;
        let mut count = 0;
        for _ in 0..self.num_epoch {
            for _ in 0..batches {
                // Random sequences (single steps without memory) inside random trajectories.
                let mut idx = Vec::with_capacity(seqs_per_batch * len);
                for _ in 0..seqs_per_batch {
                    let tr = self.rng.below(trajectories);
                    let start = self.rng.below(d.steps - len + 1);
                    idx.extend((0..len).map(|k| tr * d.steps + start + k));
                }
                let loss = self.loss(&model, &idx, len, &device);
                let grads = loss.backward();
                model = self.optim.step(lr, model, grads);
                total = Some(match total {
                    Some(t) => t + loss.detach().inner(),
                    None => loss.detach().inner(),
                });
                count += 1;
            }
        }
        let mean = super::scalar(total.expect("at least one batch"))? / count as f32;
        Ok((model, Some(mean)))
    }

    /// The loss of demo samples `idx` (whole sequences of `len` when recurrent).
    pub fn loss(&self, model: &ActorCritic, idx: &[usize], len: usize, device: &Device) -> Tensor<1> {
        let d = &self.demos;
        let rows = idx.len();
        let mut obs = Vec::with_capacity(rows * d.obs_len);
        let mut target = vec![0f32; rows * d.action_dim];
        for (r, &i) in idx.iter().enumerate() {
            obs.extend_from_slice(&d.obs[i * d.obs_len..(i + 1) * d.obs_len]);
            d.action_row(i, &mut target[r * d.action_dim..(r + 1) * d.action_dim]);
        }
        let x = tensor2(&obs, rows, d.obs_len, device);
        let target = tensor2(&target, rows, d.action_dim, device);
        let out = match model.zero_memory(rows / len, device) {
            Some(mem) => model.policy_out_sequences(x, rows / len, len, &mem, Tensor::ones([rows, 1], device)),
            None => model.policy_out(x, None).0,
        };
        if d.continuous {
            (out - target).powi_scalar(2).mean()
        } else {
            -(log_softmax(out, 1) * target).sum_dim(1).mean()
        }
    }
}
