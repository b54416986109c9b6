//! The networks (docs/architecture.md#networks): one policy shared by every lifter, acting on each lifter's
//! own observation.
//!
//! - [`Normalizer`]: optional running mean/variance of the observations, kept inside the
//!   module (as parameters that take no gradient) so that checkpoints carry it and GPU
//!   inference applies it on the device.
//! - [`Trunk`]: an MLP of `num_layers` × `hidden_units` with Swish activations, as
//!   ML-Agents builds it, optionally followed by an LSTM cell (`memory_size`).
//! - [`ActorCritic`]: separate actor and critic trunks (ML-Agents' PPO default); the actor
//!   ends in a categorical head (discrete actions) or a Gaussian head (continuous actions,
//!   state-independent log σ); the critic ends in one value head per reward signal.
//!
//! Weights are initialised from the trainer's own seeded RNG rather than burn's global
//! one, so that two runs with the same seed start from identical networks even when tests
//! run in parallel threads.

use super::lstm::{lstm_cell, lstm_sequence};
use super::rand::Rng;
use super::swish::swish;
use super::tensor::{tensor1, tensor2};
use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};

/// Everything needed to rebuild a network; saved beside every checkpoint.
#[derive(Config, Debug, PartialEq)]
pub struct NetworkConfig {
    /// Floats per observation.
    pub obs_len: usize,
    /// Discrete: the number of actions. Continuous: the action dimensions.
    pub action_dim: usize,
    #[config(default = false)]
    pub continuous: bool,
    #[config(default = 128)]
    pub hidden_units: usize,
    #[config(default = 2)]
    pub num_layers: usize,
    /// One per reward signal (extrinsic first, then GAIL).
    #[config(default = 1)]
    pub value_heads: usize,
    #[config(default = false)]
    pub normalize: bool,
    /// LSTM memory floats per agent (hidden and cell state, half each); 0: no memory.
    #[config(default = 0)]
    pub memory_size: usize,
    /// Discrete actions only: the moves the environment marks unsafe (`mask_moves`) get
    /// probability 0, as ML-Agents' discrete action masks.
    #[config(default = false)]
    pub mask_unsafe_moves: bool,
    #[config(default = 0)]
    pub seed: u64,
}

/// Reads a stored record (a policy file's metadata, a checkpoint's state) whose `network`
/// is a [`NetworkConfig`], the fields added since the file was written taking their
/// defaults: burn's `Config` derive makes every field required when deserialising, and an
/// older policy file must still load.
pub fn from_json_with_network_defaults<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> serde_json::Result<T> {
    let mut v: serde_json::Value = serde_json::from_slice(bytes)?;
    if let (Some(stored), Ok(serde_json::Value::Object(defaults))) =
        (v.get_mut("network").and_then(|n| n.as_object_mut()), serde_json::to_value(NetworkConfig::new(0, 0)))
    {
        for (key, value) in defaults {
            stored.entry(key).or_insert(value);
        }
    }
    serde_json::from_value(v)
}

impl NetworkConfig {
    /// The LSTM's hidden size (ML-Agents: memory_size holds h and c).
    pub fn lstm_hidden(&self) -> usize {
        self.memory_size / 2
    }

    /// Floats a row of the widest tensor a forward or backward pass makes: the
    /// observations, a hidden layer, the LSTM's four gates or the policy head.
    pub fn widest_row(&self) -> usize {
        self.obs_len.max(self.hidden_units).max(4 * self.lstm_hidden()).max(self.action_dim)
    }

    /// Floats a row of one pass of the update holds on the device at its peak, besides the
    /// row it reads: what the forward of both trunks and both heads makes and autodiff
    /// keeps for the backward, counted twice for the gradients the backward makes of them.
    /// An estimate from the ops, meant to be an upper bound: 1.5–2× what burn's allocator
    /// reserved on lavapipe (docs/gpu.md has the measurements).
    pub fn update_floats_per_row(&self) -> usize {
        // Per dense layer: its input, its output and the output's swish.
        let mlp = 3 * self.num_layers * self.hidden_units;
        // The input projection and its time-major copy (4 H each), the cell's saved gates
        // and tanh c' (5 H), h' and c' (2 H), the hidden states back in row order (H).
        let lstm = if self.memory_size > 0 { 16 * self.lstm_hidden() } else { 0 };
        // Logits, masked logits, the log-softmax, its exponent and the loss's products.
        let heads = 5 * self.action_dim + 2 * self.value_heads;
        let normalizer = if self.normalize { 2 * self.obs_len } else { 0 };
        2 * (2 * (mlp + lstm) + heads + normalizer)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.obs_len > 0, "network: observations must have at least one float");
        anyhow::ensure!(self.action_dim > 0, "network: need at least one action");
        anyhow::ensure!(self.hidden_units > 0, "network_settings.hidden_units must be at least 1");
        anyhow::ensure!(self.num_layers > 0, "network_settings.num_layers must be at least 1");
        anyhow::ensure!(self.value_heads > 0, "network: need at least one value head");
        anyhow::ensure!(
            self.memory_size == 0 || (self.memory_size >= 2 && self.memory_size.is_multiple_of(2)),
            "network_settings.memory.memory_size must be an even number of at least 2 (half hidden, half cell state), got {}",
            self.memory_size
        );
        Ok(())
    }
}

/// A linear layer with weights uniform in ±gain·√(3 / fan_in) (variance gain² / fan_in)
/// and zero bias, drawn from `rng`.
pub fn linear(d_in: usize, d_out: usize, gain: f64, rng: &mut Rng, device: &Device) -> Linear {
    let bound = gain * (3.0 / d_in as f64).sqrt();
    let w: Vec<f32> = (0..d_in * d_out).map(|_| ((rng.unit() * 2.0 - 1.0) * bound) as f32).collect();
    Linear {
        weight: Param::from_tensor(tensor2(&w, d_in, d_out, device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

/// Running observation statistics (Chan et al.'s parallel update), applied as
/// clamp((x − mean) / √(var + 1e-8), ±5) like ML-Agents' normaliser.
#[derive(Module, Debug)]
pub struct Normalizer {
    pub mean: Param<Tensor<1>>,
    pub var: Param<Tensor<1>>,
    /// Samples seen so far, as a one-element tensor.
    pub count: Param<Tensor<1>>,
    pub enabled: bool,
}

const NORM_CLIP: f32 = 5.0;

impl Normalizer {
    pub fn new(n: usize, enabled: bool, device: &Device) -> Self {
        let fixed = |t: Tensor<1>| Param::from_tensor(t).set_require_grad(false);
        Normalizer {
            mean: fixed(Tensor::zeros([n], device)),
            var: fixed(Tensor::ones([n], device)),
            count: fixed(Tensor::zeros([1], device)),
            enabled,
        }
    }

    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        if !self.enabled {
            return x;
        }
        let mean = self.mean.val().detach().unsqueeze_dim(0);
        let std = self.var.val().detach().add_scalar(1e-8).sqrt().unsqueeze_dim(0);
        ((x - mean) / std).clamp(-NORM_CLIP, NORM_CLIP)
    }

    /// Folds `rows` observations of `n` floats into the statistics.
    pub fn update(self, obs: &[f32], n: usize) -> anyhow::Result<Self> {
        if !self.enabled || obs.is_empty() {
            return Ok(self);
        }
        let device = self.mean.val().device();
        let mean = super::tensor::to_vec(self.mean.val())?;
        let var = super::tensor::to_vec(self.var.val())?;
        let count = super::tensor::to_vec(self.count.val())?[0] as f64;
        let rows = obs.len() / n;
        let mut new_mean = vec![0f32; n];
        let mut new_var = vec![0f32; n];
        for j in 0..n {
            let (mut s, mut s2) = (0f64, 0f64);
            for r in 0..rows {
                let x = obs[r * n + j] as f64;
                s += x;
                s2 += x * x;
            }
            let bm = s / rows as f64;
            let bv = (s2 / rows as f64 - bm * bm).max(0.0);
            let total = count + rows as f64;
            let delta = bm - mean[j] as f64;
            let m = mean[j] as f64 + delta * rows as f64 / total;
            let m2 = var[j] as f64 * count + bv * rows as f64 + delta * delta * count * rows as f64 / total;
            new_mean[j] = m as f32;
            new_var[j] = (m2 / total) as f32;
        }
        let total = (count + rows as f64) as f32;
        let set =
            |p: Param<Tensor<1>>, v: &[f32]| Param::initialized(p.id, tensor1(v, &device).set_require_grad(false));
        Ok(Normalizer {
            mean: set(self.mean, &new_mean),
            var: set(self.var, &new_var),
            count: set(self.count, &[total]),
            enabled: true,
        })
    }
}

/// A hand-written LSTM cell: gates = x·Wx + h·Wh + b, in the order input, forget, cell,
/// output, the nonlinear part one fused op ([`super::lstm`]). Written out (rather than
/// burn's sequence LSTM) because PPO needs it one step at a time during rollouts and over
/// stored sequences with stored initial states in updates.
#[derive(Module, Debug)]
pub struct LstmCell {
    pub input: Linear,
    pub recurrent: Linear,
    pub hidden: usize,
}

impl LstmCell {
    pub fn new(d_in: usize, hidden: usize, rng: &mut Rng, device: &Device) -> Self {
        let input = linear(d_in, 4 * hidden, 1.0, rng, device);
        let mut recurrent = linear(hidden, 4 * hidden, 1.0, rng, device);
        // Forget-gate bias of 1: remember by default at the start of training.
        let mut b = vec![0f32; 4 * hidden];
        b[hidden..2 * hidden].fill(1.0);
        recurrent.bias = Some(Param::from_tensor(tensor1(&b, device)));
        LstmCell { input, recurrent, hidden }
    }

    /// One step: returns (h', c').
    pub fn step(&self, x: Tensor<2>, h: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        self.step_projected(self.input.forward(x), h, c)
    }

    /// One step from the input already projected, `x·Wx` `[B, 4H]`.
    pub fn step_projected(&self, xw: Tensor<2>, h: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let hs = self.hidden;
        let [b, _] = xw.dims();
        let hc = lstm_cell(xw + self.recurrent.forward(h), c);
        (hc.clone().slice([0..b, 0..hs]), hc.slice([0..b, hs..2 * hs]))
    }
}

/// MLP body, optionally followed by an LSTM cell.
#[derive(Module, Debug)]
pub struct Trunk {
    pub layers: Vec<Linear>,
    pub lstm: Option<LstmCell>,
}

impl Trunk {
    pub fn new(c: &NetworkConfig, rng: &mut Rng, device: &Device) -> Self {
        let mut layers = vec![];
        let mut d = c.obs_len;
        for _ in 0..c.num_layers {
            layers.push(linear(d, c.hidden_units, 1.0, rng, device));
            d = c.hidden_units;
        }
        let lstm = (c.memory_size > 0).then(|| LstmCell::new(d, c.lstm_hidden(), rng, device));
        Trunk { layers, lstm }
    }

    pub fn mlp(&self, mut x: Tensor<2>) -> Tensor<2> {
        for l in &self.layers {
            x = swish(l.forward(x));
        }
        x
    }

    /// Features of a batch of single steps. With memory, `state` is (h, c) per row and the
    /// new state is returned.
    pub fn forward(
        &self,
        x: Tensor<2>,
        state: Option<(Tensor<2>, Tensor<2>)>,
    ) -> (Tensor<2>, Option<(Tensor<2>, Tensor<2>)>) {
        let x = self.mlp(x);
        match (&self.lstm, state) {
            (Some(cell), Some((h, c))) => {
                let (h, c) = cell.step(x, h, c);
                (h.clone(), Some((h, c)))
            }
            (Some(_), None) => panic!("a recurrent trunk needs its state"),
            (None, _) => (x, None),
        }
    }

    /// Features of `seqs` sequences of `len` steps, rows ordered sequence-major
    /// ([seqs·len, obs]); `h0`, `c0` are each sequence's stored initial state, and `keep`
    /// ([seqs·len, 1]) is 0 where an episode starts inside a sequence, zeroing the memory
    /// before that step. Returns the features in the same row order.
    pub fn forward_sequences(
        &self,
        x: Tensor<2>,
        seqs: usize,
        len: usize,
        h0: Tensor<2>,
        c0: Tensor<2>,
        keep: Tensor<2>,
    ) -> Tensor<2> {
        let x = self.mlp(x);
        let Some(cell) = &self.lstm else { return x };
        // The input projection of every step at once, both biases in it, then time-major
        // for the recurrence, which is one op (`lstm_sequence`, for its backward).
        let mut xw = cell.input.forward(x);
        if let Some(bias) = &cell.recurrent.bias {
            xw = xw + bias.val().unsqueeze_dim(0);
        }
        let g = xw.dims()[1];
        let time_major =
            |t: Tensor<2>, cols: usize| t.reshape([seqs, len, cols]).swap_dims(0, 1).reshape([len * seqs, cols]);
        let keep = keep.reshape([seqs, len]).swap_dims(0, 1);
        let hs = lstm_sequence(time_major(xw, g), cell.recurrent.weight.val(), h0, c0, keep);
        let h = cell.hidden;
        hs.reshape([len, seqs, h]).swap_dims(0, 1).reshape([seqs * len, h])
    }

    pub fn out_dim(&self, c: &NetworkConfig) -> usize {
        if c.memory_size > 0 { c.lstm_hidden() } else { c.hidden_units }
    }
}

/// The policy and its critic.
#[derive(Module, Debug)]
pub struct ActorCritic {
    pub normalizer: Normalizer,
    pub actor: Trunk,
    /// Logits (discrete) or Gaussian means (continuous).
    pub policy_head: Linear,
    /// Continuous actions: log σ per dimension, independent of the state.
    pub log_std: Option<Param<Tensor<1>>>,
    pub critic: Trunk,
    /// Column k is the value of reward signal k: one linear head per signal, stored as
    /// the columns of one layer.
    pub value_heads: Linear,
}

/// Recurrent state of a batch of agents: (actor h, actor c, critic h, critic c).
pub type Memory = [Tensor<2>; 4];

impl ActorCritic {
    pub fn new(c: &NetworkConfig, device: &Device) -> anyhow::Result<Self> {
        c.validate()?;
        let mut rng = Rng::new(c.seed);
        let actor = Trunk::new(c, &mut rng, device);
        let critic = Trunk::new(c, &mut rng, device);
        let d = actor.out_dim(c);
        // A near-uniform initial policy; value heads at unit scale.
        let policy_head = linear(d, c.action_dim, 0.01, &mut rng, device);
        let value_heads = linear(d, c.value_heads, 1.0, &mut rng, device);
        let log_std = c.continuous.then(|| Param::from_tensor(Tensor::zeros([c.action_dim], device)));
        Ok(ActorCritic {
            normalizer: Normalizer::new(c.obs_len, c.normalize, device),
            actor,
            policy_head,
            log_std,
            critic,
            value_heads,
        })
    }

    /// Zero memory for `n` agents.
    pub fn zero_memory(&self, n: usize, device: &Device) -> Option<Memory> {
        let h = self.actor.lstm.as_ref()?.hidden;
        let z = || Tensor::zeros([n, h], device);
        Some([z(), z(), z(), z()])
    }

    /// Policy head output for single steps: logits or means `[B, action_dim]`.
    pub fn policy_out(&self, obs: Tensor<2>, mem: Option<&Memory>) -> (Tensor<2>, Option<(Tensor<2>, Tensor<2>)>) {
        let x = self.normalizer.forward(obs);
        let (f, state) = self.actor.forward(x, mem.map(|m| (m[0].clone(), m[1].clone())));
        (self.policy_head.forward(f), state)
    }

    /// Values `[B, heads]` for single steps.
    pub fn values(&self, obs: Tensor<2>, mem: Option<&Memory>) -> (Tensor<2>, Option<(Tensor<2>, Tensor<2>)>) {
        let x = self.normalizer.forward(obs);
        let (f, state) = self.critic.forward(x, mem.map(|m| (m[2].clone(), m[3].clone())));
        (self.value_heads.forward(f), state)
    }

    /// One step of both heads, with the new memory.
    pub fn step(&self, obs: Tensor<2>, mem: Option<&Memory>) -> (Tensor<2>, Tensor<2>, Option<Memory>) {
        let (out, a) = self.policy_out(obs.clone(), mem);
        let (v, c) = self.values(obs, mem);
        let mem = match (a, c) {
            (Some((ah, ac)), Some((ch, cc))) => Some([ah, ac, ch, cc]),
            _ => None,
        };
        (out, v, mem)
    }

    /// Policy output over stored sequences (see [`Trunk::forward_sequences`]).
    pub fn policy_out_sequences(
        &self,
        obs: Tensor<2>,
        seqs: usize,
        len: usize,
        mem0: &Memory,
        keep: Tensor<2>,
    ) -> Tensor<2> {
        let x = self.normalizer.forward(obs);
        self.policy_head.forward(self.actor.forward_sequences(x, seqs, len, mem0[0].clone(), mem0[1].clone(), keep))
    }

    /// Values over stored sequences.
    pub fn values_sequences(
        &self,
        obs: Tensor<2>,
        seqs: usize,
        len: usize,
        mem0: &Memory,
        keep: Tensor<2>,
    ) -> Tensor<2> {
        let x = self.normalizer.forward(obs);
        self.value_heads.forward(self.critic.forward_sequences(x, seqs, len, mem0[2].clone(), mem0[3].clone(), keep))
    }
}

/// Log-probabilities of taken actions and the entropy of the policy, per row.
pub struct Evaluated {
    pub logp: Tensor<1>,
    pub entropy: Tensor<1>,
}

/// Discrete: `out` are logits, `actions` one-hot rows. Continuous: `out` are means,
/// `actions` the raw (unclipped) sampled actions.
pub fn evaluate(out: Tensor<2>, log_std: Option<Tensor<1>>, actions: Tensor<2>) -> Evaluated {
    match log_std {
        None => {
            let logp_all = log_softmax(out, 1);
            let p = logp_all.clone().exp();
            let logp = (logp_all.clone() * actions).sum_dim(1).squeeze_dim(1);
            let entropy = -(p * logp_all).sum_dim(1).squeeze_dim(1);
            Evaluated { logp, entropy }
        }
        Some(ls) => {
            let [b, d] = out.dims();
            let ls2 = ls.unsqueeze_dim::<2>(0).expand([b, d]);
            let z = (actions - out) / ls2.clone().exp();
            let half_log_tau = 0.5 * std::f32::consts::TAU.ln();
            let logp =
                (z.powi_scalar(2).mul_scalar(-0.5) - ls2.clone()).sub_scalar(half_log_tau).sum_dim(1).squeeze_dim(1);
            let entropy = ls2.add_scalar(0.5 + half_log_tau).sum_dim(1).squeeze_dim(1);
            Evaluated { logp, entropy }
        }
    }
}

/// The logit a masked action gets: its probability underflows to exactly 0 in f32, so it
/// is never sampled and adds nothing to the entropy or the gradients.
pub const MASKED_LOGIT: f32 = -1.0e9;

/// The actions of `unsafe_moves` bits `bits` that a policy masks: the unsafe ones, or none
/// where every action is unsafe (the four moves without a stay action), since the policy
/// must still choose one.
pub fn masked_actions(bits: u32, action_dim: usize) -> u32 {
    let every = (1u32 << action_dim) - 1;
    if bits & every == every { 0 } else { bits & every }
}

/// [`mask_rows`] as tensor ops, from `[agents]` `unsafe_moves` bits on the device (a row
/// with every action set masks nothing).
pub fn mask_logits(bits: Tensor<1, Int>, dim: usize) -> Tensor<2> {
    let [n] = bits.dims();
    let device = bits.device();
    let powers: Vec<i32> = (0..dim as u32).map(|a| 1 << a).collect();
    let powers = Tensor::<1, Int>::from_data(TensorData::new(powers, [dim]), &device).unsqueeze_dim::<2>(0);
    let set = bits.unsqueeze_dim::<2>(1).repeat_dim(1, dim).div(powers.repeat_dim(0, n)).remainder_scalar(2).float();
    let every = set.clone().sum_dim(1).equal_elem(dim as f32).repeat_dim(1, dim);
    set.mask_fill(every, 0.0).mul_scalar(MASKED_LOGIT)
}

/// What to add to the logits of agents whose `unsafe_moves` bits are `bits`: `[agents,
/// action_dim]` rows of 0, and [`MASKED_LOGIT`] for each masked action
/// ([`masked_actions`]).
pub fn mask_rows(bits: &[u32], action_dim: usize) -> Vec<f32> {
    let mut out = vec![0.0; bits.len() * action_dim];
    for (row, &b) in out.chunks_mut(action_dim).zip(bits) {
        let b = masked_actions(b, action_dim);
        for (a, x) in row.iter_mut().enumerate() {
            if b >> a & 1 != 0 {
                *x = MASKED_LOGIT;
            }
        }
    }
    out
}

/// Action probabilities from logits, on the host.
pub fn probabilities(logits: Tensor<2>) -> anyhow::Result<Vec<f32>> {
    super::tensor::to_vec(softmax(logits, 1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::infer::policy::{Mode, Policy};
    use crate::learn::nn::device::{DEFAULT_CPU, cpu_device};
    use crate::learn::nn::tensor::{one_hot, to_vec};

    fn obs(n: usize, len: usize, seed: u64) -> Vec<f32> {
        let mut r = Rng::new(seed);
        (0..n * len).map(|_| (r.normal() * 2.0 + 1.0) as f32).collect()
    }

    #[test]
    fn sampled_log_probabilities_match_the_training_evaluation() {
        let dev = cpu_device(DEFAULT_CPU);
        for continuous in [false, true] {
            let c = NetworkConfig::new(9, if continuous { 2 } else { 4 })
                .with_continuous(continuous)
                .with_hidden_units(8)
                .with_seed(3);
            let mut m = ActorCritic::new(&c, &dev).unwrap();
            if let Some(ls) = m.log_std.take() {
                m.log_std = Some(Param::initialized(ls.id, tensor1(&[-0.3, 0.4], &dev)));
            }
            let p = Policy::new(c.clone(), m);
            let x = obs(6, 9, 1);
            let (d, _) = p.act(&x, None, None, &mut Rng::new(2), Mode::Sample, false).unwrap();
            let actions = if continuous { d.actions_continuous.clone() } else { one_hot(&d.actions, 4) };
            let out = p.model.policy_out(tensor2(&x, 6, 9, &dev), None).0;
            let ev = evaluate(out, p.model.log_std.as_ref().map(|l| l.val()), tensor2(&actions, 6, c.action_dim, &dev));
            let logp = to_vec(ev.logp).unwrap();
            for (a, b) in logp.iter().zip(&d.logp) {
                assert!((a - b).abs() < 1e-4, "continuous {continuous}: evaluated {a}, sampled {b}");
            }
            let ent = to_vec(ev.entropy).unwrap();
            let expected = if continuous { 2.0 * (0.5 + 0.5 * std::f32::consts::TAU.ln()) + 0.1 } else { 4f32.ln() };
            assert!(ent.iter().all(|e| (e - expected).abs() < 0.05), "entropy {ent:?}, expected about {expected}");
        }
    }

    #[test]
    fn a_masked_move_is_never_sampled_and_training_sees_the_same_probabilities() {
        let dev = cpu_device(DEFAULT_CPU);
        let c = NetworkConfig::new(9, 5).with_hidden_units(8).with_seed(4).with_mask_unsafe_moves(true);
        let p = Policy::new(c.clone(), ActorCritic::new(&c, &dev).unwrap());
        let n = 64;
        let x = obs(n, 9, 7);
        // Every mask of the four moves; the fifth action (stay) is never masked.
        let bits: Vec<u32> = (0..n as u32).map(|i| i % 16).collect();
        assert!(
            p.act(&x, None, None, &mut Rng::new(1), Mode::Sample, false).unwrap_err().to_string().contains("no mask")
        );
        let mut rng = Rng::new(1);
        for _ in 0..20 {
            let (d, _) = p.act(&x, Some(&bits), None, &mut rng, Mode::Sample, false).unwrap();
            for (i, &a) in d.actions.iter().enumerate() {
                assert_eq!(bits[i] >> a & 1, 0, "agent {i} sampled masked move {a} (mask {:04b})", bits[i]);
            }
            let out = p.model.policy_out(tensor2(&x, n, 9, &dev), None).0 + tensor2(&mask_rows(&bits, 5), n, 5, &dev);
            let ev = evaluate(out, None, tensor2(&one_hot(&d.actions, 5), n, 5, &dev));
            for (i, (a, b)) in to_vec(ev.logp).unwrap().iter().zip(&d.logp).enumerate() {
                assert!((a - b).abs() < 1e-4, "agent {i}: evaluated {a}, sampled {b}");
            }
            // Entropy over the allowed actions only: at most ln(allowed).
            for (i, e) in to_vec(ev.entropy).unwrap().iter().enumerate() {
                let allowed = (5 - bits[i].count_ones()) as f32;
                assert!(*e <= allowed.ln() + 1e-4, "agent {i}: entropy {e} over {allowed} allowed actions");
            }
        }
        // Without a stay action, a lifter whose four moves are all unsafe must still move:
        // nothing is masked for it, the others keep their masks.
        assert_eq!(masked_actions(0b1111, 4), 0);
        assert_eq!(masked_actions(0b1111, 5), 0b1111);
        assert_eq!(mask_rows(&[0b1111, 0b0101], 4), [0.0, 0.0, 0.0, 0.0, MASKED_LOGIT, 0.0, MASKED_LOGIT, 0.0]);
    }

    #[test]
    fn a_network_record_written_before_a_field_existed_reads_with_its_default() {
        #[derive(serde::Deserialize)]
        struct Meta {
            network: NetworkConfig,
            scenario: String,
        }
        let c = NetworkConfig::new(9, 4).with_mask_unsafe_moves(true).with_hidden_units(8);
        let mut v = serde_json::json!({ "network": c, "scenario": "paper-6" });
        v["network"].as_object_mut().unwrap().remove("mask_unsafe_moves");
        let old = serde_json::to_vec(&v).unwrap();
        assert!(serde_json::from_slice::<Meta>(&old).is_err(), "burn's derive should need every field");
        let m: Meta = from_json_with_network_defaults(&old).unwrap();
        assert!(!m.network.mask_unsafe_moves && m.network.hidden_units == 8 && m.scenario == "paper-6");
    }

    #[test]
    fn the_normaliser_tracks_the_mean_and_variance_of_everything_seen() {
        let dev = cpu_device(DEFAULT_CPU);
        let (a, b) = (obs(50, 3, 4), obs(70, 3, 5));
        let n = Normalizer::new(3, true, &dev).update(&a, 3).unwrap().update(&b, 3).unwrap();
        let all = [a, b].concat();
        let mean = to_vec(n.mean.val()).unwrap();
        let var = to_vec(n.var.val()).unwrap();
        for j in 0..3 {
            let xs: Vec<f64> = all.chunks(3).map(|r| r[j] as f64).collect();
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
            assert!(
                (mean[j] as f64 - m).abs() < 1e-4 && (var[j] as f64 - v).abs() < 1e-3,
                "column {j}: {} {} vs {m} {v}",
                mean[j],
                var[j]
            );
        }
        assert_eq!(to_vec(n.count.val()).unwrap(), vec![120.0]);
        let y = to_vec(n.forward(tensor2(&all, 120, 3, &dev))).unwrap();
        let ym = y.iter().step_by(3).map(|&v| v as f64).sum::<f64>() / 120.0;
        assert!(ym.abs() < 1e-3, "normalised mean {ym}");
    }

    #[test]
    fn replaying_a_sequence_equals_stepping_it_with_resets() {
        let dev = cpu_device(DEFAULT_CPU);
        let c = NetworkConfig::new(5, 3).with_hidden_units(8).with_memory_size(6).with_seed(7);
        let m = ActorCritic::new(&c, &dev).unwrap();
        let (seqs, len) = (2, 4);
        let x = obs(seqs * len, 5, 8);
        // Sequence 1 has an episode start at its step 2.
        let mut keep = vec![1f32; seqs * len];
        keep[len + 2] = 0.0;
        let mem0 = m.zero_memory(seqs, &dev).unwrap();
        let replay = to_vec(m.policy_out_sequences(
            tensor2(&x, seqs * len, 5, &dev),
            seqs,
            len,
            &mem0,
            tensor2(&keep, seqs * len, 1, &dev),
        ))
        .unwrap();
        for s in 0..seqs {
            let mut mem = m.zero_memory(1, &dev).unwrap();
            for t in 0..len {
                if keep[s * len + t] == 0.0 {
                    mem = m.zero_memory(1, &dev).unwrap();
                }
                let row = &x[(s * len + t) * 5..(s * len + t + 1) * 5];
                let (out, _, next) = m.step(tensor2(row, 1, 5, &dev), Some(&mem));
                mem = next.unwrap();
                let out = to_vec(out).unwrap();
                for k in 0..3 {
                    let r = replay[(s * len + t) * 3 + k];
                    assert!((out[k] - r).abs() < 1e-5, "sequence {s} step {t}: stepped {}, replayed {r}", out[k]);
                }
            }
        }
    }
}
