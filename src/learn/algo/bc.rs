//! Behavioural cloning (ML-Agents' BC module): after each PPO update, its own optimizer
//! steps the policy towards the demonstrator's actions — cross-entropy for discrete
//! actions, mean squared error of the Gaussian mean for continuous ones. As in ML-Agents,
//! `strength` scales BC's learning rate (the policy's × strength), which anneals linearly
//! to zero over `steps` decisions (constant when `steps` is 0).
//!
//! Beyond ML-Agents, DAgger: the demonstrator is a planner that can act from any state,
//! so the trainer may label the learner's own visited states with its actions
//! ([`Bc::add_labelled`]). Those samples join the recorded ones, so the policy also learns
//! what to do once it is off the demonstrator's path; the oldest give way to new ones
//! beyond `max_labelled`.

use crate::learn::data::demos::Demos;
use crate::learn::nn::adam::{Adam, AdamConfig, fresh_leaves};
use crate::learn::nn::model::ActorCritic;
use crate::learn::nn::rand::Rng;
use crate::learn::nn::tensor::{scalar, tensor2};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use std::collections::VecDeque;

/// Observations and the demonstrator's actions, in trajectories (each contiguous, in
/// time order, with no episode start inside).
#[derive(Clone, Debug, Default)]
pub struct Samples {
    pub obs_len: usize,
    pub action_dim: usize,
    pub continuous: bool,
    obs: Vec<f32>,
    /// Discrete: one index per sample; continuous: `action_dim` values per sample.
    actions: Vec<u32>,
    actions_continuous: Vec<f32>,
    /// (first sample, length) of each trajectory, back to back in sample order, so the
    /// `k`-th sample counted over all trajectories is sample `k`.
    trajectories: Vec<(usize, usize)>,
}

impl Samples {
    /// Every recorded trajectory (one per episode and lifter).
    pub fn from_demos(d: &Demos) -> Self {
        let trajectories = (0..d.episodes * d.lifters).map(|k| (k * d.steps, d.steps)).collect();
        Samples {
            obs_len: d.obs_len,
            action_dim: d.action_dim,
            continuous: d.continuous,
            obs: d.obs.clone(),
            actions: d.actions.clone(),
            actions_continuous: d.actions_continuous.clone(),
            trajectories,
        }
    }

    pub fn len(&self) -> usize {
        self.trajectories.last().map_or(0, |&(start, len)| start + len)
    }

    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    /// The trajectory holding sample `k` (BC draws one per sequence, so a search, not a
    /// walk over every DAgger piece).
    fn locate(&self, k: usize) -> (usize, usize) {
        let after = self.trajectories.partition_point(|&(start, _)| start <= k);
        self.trajectories[after.checked_sub(1).expect("a sample to locate")]
    }

    fn push(&mut self, obs: &[f32], discrete: &[u32], continuous: &[f32]) {
        let start = self.obs.len() / self.obs_len;
        let len = obs.len() / self.obs_len;
        self.obs.extend_from_slice(obs);
        self.actions.extend_from_slice(discrete);
        self.actions_continuous.extend_from_slice(continuous);
        self.trajectories.push((start, len));
    }

    /// The action of sample `i` as a policy-head row: one-hot or the continuous values.
    fn action_row(&self, i: usize, out: &mut [f32]) {
        if self.continuous {
            out.copy_from_slice(&self.actions_continuous[i * self.action_dim..(i + 1) * self.action_dim]);
        } else {
            out.fill(0.0);
            out[self.actions[i] as usize] = 1.0;
        }
    }
}

pub struct Bc {
    pub demos: Samples,
    /// DAgger's labelled samples, oldest first, a [`Samples`] each round.
    pub labelled: VecDeque<Samples>,
    /// At most this many labelled samples are kept.
    pub max_labelled: usize,
    pub base_lr: f64,
    /// Decisions over which the learning rate anneals (0: constant).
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
        demos: &Demos,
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
            demos: Samples::from_demos(demos),
            labelled: VecDeque::new(),
            max_labelled: 0,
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

    /// DAgger: the learner's rollout of `steps` decisions of `agents` agents (step-major,
    /// index `t·agents + a`), labelled with the demonstrator's discrete moves (or, for a
    /// continuous-action scenario, `action_dim` values each). Each agent's trajectory is
    /// cut where an episode ended (`dones`, also step-major); pieces shorter than a
    /// training sequence are left out.
    #[allow(clippy::too_many_arguments)]
    pub fn add_labelled(
        &mut self,
        obs: &[f32],
        labels: &[u32],
        labels_continuous: &[f32],
        dones: &[bool],
        steps: usize,
        agents: usize,
    ) {
        let d = &self.demos;
        let (ol, ad, cont) = (d.obs_len, d.action_dim, d.continuous);
        let mut round = Samples { obs_len: ol, action_dim: ad, continuous: cont, ..Samples::default() };
        let (mut o, mut a, mut c) = (vec![], vec![], vec![]);
        for agent in 0..agents {
            for t in 0..steps {
                let i = t * agents + agent;
                o.extend_from_slice(&obs[i * ol..(i + 1) * ol]);
                if cont {
                    c.extend_from_slice(&labels_continuous[i * ad..(i + 1) * ad]);
                } else {
                    a.push(labels[i]);
                }
                // The decision that ended an episode closes the piece.
                if dones[i] || t + 1 == steps {
                    if o.len() / ol >= self.sequence_length {
                        round.push(&o, &a, &c);
                    }
                    o.clear();
                    a.clear();
                    c.clear();
                }
            }
        }
        if round.is_empty() {
            return;
        }
        self.labelled.push_back(round);
        while self.labelled.iter().map(Samples::len).sum::<usize>() > self.max_labelled && self.labelled.len() > 1 {
            self.labelled.pop_front();
        }
    }

    /// Every source of samples: the recordings, then DAgger's rounds.
    fn sources(&self) -> impl Iterator<Item = &Samples> {
        std::iter::once(&self.demos).chain(self.labelled.iter())
    }

    /// A random sequence of `len` samples (one sample without memory), uniform over
    /// every sample of every source: (source, first sample).
    fn draw(&mut self, len: usize) -> (usize, usize) {
        let total: usize = self.sources().map(Samples::len).sum();
        let mut k = self.rng.below(total);
        let mut found = None;
        for (s, src) in self.sources().enumerate() {
            if k < src.len() {
                found = Some((s, src.locate(k)));
                break;
            }
            k -= src.len();
        }
        let (s, (start, tl)) = found.expect("k is below the total");
        (s, start + self.rng.below(tl.saturating_sub(len) + 1))
    }

    /// One BC update; returns the model and the mean loss. Skipped once the learning rate
    /// has annealed to zero.
    pub fn update(&mut self, mut model: ActorCritic, agent_steps: u64) -> anyhow::Result<(ActorCritic, Option<f32>)> {
        let lr = self.learning_rate(agent_steps);
        if lr <= 0.0 {
            return Ok((model, None));
        }
        let device = model.policy_head.weight.val().device();
        let shortest = self.sources().flat_map(|s| s.trajectories.iter().map(|t| t.1)).min().unwrap_or(1);
        let len = self.sequence_length.min(shortest).max(1);
        let seqs_per_batch = (self.batch_size / len).max(1);
        let every: usize = self.sources().map(Samples::len).sum();
        let per_update = if self.samples_per_update == 0 { every } else { self.samples_per_update };
        let batches = (per_update / (seqs_per_batch * len)).max(1);
        let mut total = None::<Tensor<1>>;
        let mut count = 0;
        for _ in 0..self.num_epoch {
            for _ in 0..batches {
                let picks: Vec<(usize, usize)> = (0..seqs_per_batch).map(|_| self.draw(len)).collect();
                let (grads, loss) = self.halved_gradients(&model, &picks, len, &device);
                model = self.optim.step_params(lr, model, grads);
                total = Some(match total {
                    Some(t) => t + loss,
                    None => loss,
                });
                count += 1;
            }
        }
        let mean = scalar(total.expect("at least one batch"))? / count as f32;
        Ok((model, Some(mean)))
    }

    /// The gradient of the mean loss over `picks`, keyed by parameter, in two halves on
    /// two threads (each half's summed loss over all the batch's rows; the second on its
    /// own parameter leaves, [`fresh_leaves`]), and that mean loss.
    fn halved_gradients(
        &self,
        model: &ActorCritic,
        picks: &[(usize, usize)],
        len: usize,
        device: &Device,
    ) -> (Vec<GradientsParams>, Tensor<1>) {
        let rows = (picks.len() * len) as f32;
        let half = |model: &ActorCritic, picks: &[(usize, usize)]| {
            let loss = self.summed_loss(model, picks, len, device).div_scalar(rows);
            (GradientsParams::from_grads(loss.backward(), model), loss.detach().inner())
        };
        let (first, second) = picks.split_at(picks.len().div_ceil(2));
        if second.is_empty() {
            let (g, loss) = half(model, first);
            return (vec![g], loss);
        }
        let twin = fresh_leaves(model.clone());
        let ((ga, la), (gb, lb)) = rayon::join(|| half(model, first), || half(&twin, second));
        (vec![ga, gb], la + lb)
    }

    /// The loss of sequences of `len` samples starting at `picks` (source, first sample),
    /// summed over their samples.
    pub fn summed_loss(&self, model: &ActorCritic, picks: &[(usize, usize)], len: usize, device: &Device) -> Tensor<1> {
        let sources: Vec<&Samples> = self.sources().collect();
        let (ol, ad) = (self.demos.obs_len, self.demos.action_dim);
        let rows = picks.len() * len;
        let mut obs = Vec::with_capacity(rows * ol);
        let mut target = vec![0f32; rows * ad];
        let mut r = 0;
        for &(s, first) in picks {
            for i in first..first + len {
                obs.extend_from_slice(&sources[s].obs[i * ol..(i + 1) * ol]);
                sources[s].action_row(i, &mut target[r * ad..(r + 1) * ad]);
                r += 1;
            }
        }
        let x = tensor2(&obs, rows, ol, device);
        let target = tensor2(&target, rows, ad, device);
        let out = match model.zero_memory(picks.len(), device) {
            Some(mem) => model.policy_out_sequences(x, picks.len(), len, &mem, Tensor::ones([rows, 1], device)),
            None => model.policy_out(x, None).0,
        };
        if self.demos.continuous {
            // Each sample's mean over its action values, as the batch's MSE takes it.
            (out - target).powi_scalar(2).sum().div_scalar(ad as f32)
        } else {
            -(log_softmax(out, 1) * target).sum()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::device::{DEFAULT_CPU, cpu_device};
    use crate::learn::nn::model::NetworkConfig;
    use crate::learn::nn::tensor::to_vec;
    use burn::module::{ModuleVisitor, Param};

    /// The two halves' gradients, each on its own parameter leaves, sum to the gradient of
    /// the whole batch's mean loss, parameter by parameter (a recurrent actor, so the
    /// halves are whole sequences).
    #[test]
    fn the_halves_gradients_sum_to_the_whole_batchs() {
        let (obs_len, actions, steps) = (6, 4, 40);
        let mut rng = Rng::new(3);
        let demos = Demos {
            scenario: "test".into(),
            obs_len,
            continuous: false,
            action_dim: actions,
            lifters: 2,
            episodes: 1,
            steps,
            decision_period: 1,
            seed: 0,
            noise: 0.0,
            bricks_delivered: 0,
            obs: (0..2 * steps * obs_len).map(|_| rng.normal() as f32).collect(),
            actions: (0..2 * steps).map(|_| rng.below(actions) as u32).collect(),
            actions_continuous: vec![],
        };
        let device = cpu_device(DEFAULT_CPU).autodiff();
        let c = NetworkConfig::new(obs_len, actions).with_hidden_units(8).with_memory_size(6).with_seed(5);
        let model = ActorCritic::new(&c, &device).unwrap();
        let mut bc = Bc::new(&demos, 1e-3, 1.0, 0, 64, 1, 64, 8, 9);
        let picks: Vec<(usize, usize)> = (0..5).map(|_| bc.draw(8)).collect();
        let (halves, _) = bc.halved_gradients(&model, &picks, 8, &device);
        assert_eq!(halves.len(), 2, "five sequences make two halves");
        let whole = bc.summed_loss(&model, &picks, 8, &device).div_scalar(40.0);
        let whole = GradientsParams::from_grads(whole.backward(), &model);

        struct Compare<'a> {
            whole: &'a GradientsParams,
            halves: &'a [GradientsParams],
            compared: usize,
        }
        impl ModuleVisitor for Compare<'_> {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                let Some(whole) = self.whole.get::<D>(param.id) else { return };
                let sum = self.halves.iter().filter_map(|g| g.get::<D>(param.id)).reduce(|a, b| a + b).unwrap();
                let (w, s) = (to_vec(whole).unwrap(), to_vec(sum).unwrap());
                for (i, (a, b)) in w.iter().zip(&s).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                        "parameter {:?} [{i}]: whole {a}, halves {b}",
                        param.id
                    );
                }
                self.compared += 1;
            }
        }
        let mut compare = Compare { whole: &whole, halves: &halves, compared: 0 };
        model.visit(&mut compare);
        assert!(compare.compared >= 6, "the actor's trunk, LSTM and head were compared ({})", compare.compared);
    }
}
