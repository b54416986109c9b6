//! GAIL (ML-Agents' reward signal): a discriminator D(observation, action) learns to tell
//! the demonstrator's pairs (D → 1) from the policy's (D → 0), and the policy is paid
//! −log(1 − D) × strength for looking like the demonstrator, with its own γ and value head.
//!
//! Discriminator loss: −mean(log D_expert + log(1 − D_policy)), plus the gradient penalty
//! 10 · mean((‖∇ₒD(x̂)‖ − 1)²) on inputs x̂ interpolated between expert and policy pairs,
//! one uniform draw per input element, and the gradient's norm over the observation part
//! only, as ML-Agents takes it (logged as "GAIL grad mag loss"). burn has first-order autodiff only, so ∇ₓD is written
//! out in closed form as tensor ops ([`Discriminator::input_gradient`]: backpropagation
//! through the MLP by hand) and that expression is differentiated once by autodiff.

use crate::learn::data::demos::Demos;
use crate::learn::nn::adam::{Adam, AdamConfig};
use crate::learn::nn::model::linear;
use crate::learn::nn::rand::Rng;
use crate::learn::nn::swish::{swish, swish_slope};
use crate::learn::nn::tensor::{scalar, tensor2, to_vec};
use crate::learn::rollout::Rollout;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{sigmoid, softplus};
use std::sync::Arc;

pub const GRADIENT_PENALTY_WEIGHT: f64 = 10.0;

/// Two Swish layers and a logit: D(x) = σ(z(x)).
#[derive(Module, Debug)]
pub struct Discriminator {
    pub l1: Linear,
    pub l2: Linear,
    pub out: Linear,
}

/// (swish(u), swish′(u)), each one fused op with a closed-form backward.
fn swish_and_slope(u: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    (swish(u.clone()), swish_slope(u))
}

impl Discriminator {
    pub fn new(d_in: usize, hidden: usize, seed: u64, device: &Device) -> Self {
        let mut rng = Rng::new(seed ^ 0x6a11);
        Discriminator {
            l1: linear(d_in, hidden, 1.0, &mut rng, device),
            l2: linear(hidden, hidden, 1.0, &mut rng, device),
            out: linear(hidden, 1, 1.0, &mut rng, device),
        }
    }

    /// Logits z `[B, 1]`.
    pub fn logits(&self, x: Tensor<2>) -> Tensor<2> {
        self.out.forward(swish(self.l2.forward(swish(self.l1.forward(x)))))
    }

    /// (D(x) `[B, 1]`, ∇ₓD(x) `[B, d_in]`), the gradient by the chain rule written out:
    /// with u₁ = xW₁ + b₁, h₁ = swish(u₁), u₂ = h₁W₂ + b₂, h₂ = swish(u₂), z = h₂w₃ + b₃,
    /// ∂D/∂z = D(1 − D), ∇h₂ = ∂D/∂z · w₃ᵀ, ∇u₂ = ∇h₂ ⊙ swish′(u₂), ∇h₁ = ∇u₂W₂ᵀ,
    /// ∇u₁ = ∇h₁ ⊙ swish′(u₁), ∇x = ∇u₁W₁ᵀ. (burn's weights are [in, out]: y = xW + b.)
    pub fn input_gradient(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let (h1, slope1) = swish_and_slope(self.l1.forward(x));
        let (h2, slope2) = swish_and_slope(self.l2.forward(h1));
        let d = sigmoid(self.out.forward(h2));
        let dz = d.clone() * d.clone().neg().add_scalar(1.0);
        let g_h2 = dz.matmul(self.out.weight.val().transpose());
        let g_u2 = g_h2 * slope2;
        let g_h1 = g_u2.matmul(self.l2.weight.val().transpose());
        let g_u1 = g_h1 * slope1;
        (d, g_u1.matmul(self.l1.weight.val().transpose()))
    }
}

#[derive(Clone, Copy, Debug, Default)]
pub struct GailLosses {
    pub loss: f32,
    pub grad_mag_loss: f32,
    /// Mean D over the expert and the policy pairs of the last batch.
    pub expert_estimate: f32,
    pub policy_estimate: f32,
}

pub struct Gail {
    pub demos: Arc<Demos>,
    pub strength: f64,
    pub use_actions: bool,
    pub learning_rate: f64,
    /// On the training (autodiff) device.
    pub disc: Discriminator,
    pub optim: Adam,
    pub rng: Rng,
    pub device: Device,
    input_len: usize,
}

impl Gail {
    pub fn new(
        demos: Arc<Demos>,
        strength: f64,
        use_actions: bool,
        learning_rate: f64,
        hidden: usize,
        seed: u64,
        device: &Device,
    ) -> Self {
        let input_len = demos.obs_len + if use_actions { demos.action_dim } else { 0 };
        let train_device = device.clone().autodiff();
        Gail {
            disc: Discriminator::new(input_len, hidden, seed, &train_device),
            demos,
            strength,
            use_actions,
            learning_rate,
            optim: Adam::new(AdamConfig::default()),
            rng: Rng::new(seed ^ 0x6a12),
            device: train_device,
            input_len,
        }
    }

    /// Discriminator inputs for rollout steps `idx`.
    fn policy_inputs(&self, ro: &Rollout, idx: &[usize]) -> Vec<f32> {
        let mut x = Vec::with_capacity(idx.len() * self.input_len);
        let ad = ro.action_dim;
        for &i in idx {
            x.extend_from_slice(&ro.obs[i * ro.obs_len..(i + 1) * ro.obs_len]);
            if self.use_actions {
                if ro.continuous {
                    x.extend_from_slice(&ro.actions_continuous[i * ad..(i + 1) * ad]);
                } else {
                    let s = x.len();
                    x.resize(s + ad, 0.0);
                    x[s + ro.actions[i] as usize] = 1.0;
                }
            }
        }
        x
    }

    fn expert_inputs(&mut self, n: usize) -> Vec<f32> {
        let d = &self.demos;
        let mut x = Vec::with_capacity(n * self.input_len);
        let mut row = vec![0f32; d.action_dim];
        for _ in 0..n {
            let i = self.rng.below(d.samples());
            x.extend_from_slice(&d.obs[i * d.obs_len..(i + 1) * d.obs_len]);
            if self.use_actions {
                d.action_row(i, &mut row);
                x.extend_from_slice(&row);
            }
        }
        x
    }

    /// The GAIL reward −log(1 − D) × strength = softplus(z) × strength for every step of
    /// the rollout, written into reward column `head`.
    pub fn add_rewards(&self, ro: &mut Rollout, head: usize) -> anyhow::Result<()> {
        let disc = self.disc.valid();
        let device = self.device.clone().inner();
        let len = ro.steps * ro.agents;
        let chunk = 4096;
        for start in (0..len).step_by(chunk) {
            let idx: Vec<usize> = (start..(start + chunk).min(len)).collect();
            let x = tensor2(&self.policy_inputs(ro, &idx), idx.len(), self.input_len, &device);
            let r = to_vec(softplus(disc.logits(x), 1.0))?;
            for (k, &i) in idx.iter().enumerate() {
                ro.rewards[i * ro.heads + head] = (r[k] as f64 * self.strength) as f32;
            }
        }
        Ok(())
    }

    /// The discriminator's loss terms on a policy batch and an expert batch of equal size.
    pub fn losses(&mut self, policy_x: &[f32], expert_x: &[f32]) -> (Tensor<1>, Tensor<1>, Tensor<2>, Tensor<2>) {
        let b = policy_x.len() / self.input_len;
        let xp = tensor2(policy_x, b, self.input_len, &self.device);
        let xe = tensor2(expert_x, b, self.input_len, &self.device);
        let zp = self.disc.logits(xp.clone());
        let ze = self.disc.logits(xe.clone());
        // log σ(z) = −softplus(−z), log(1 − σ(z)) = −softplus(z): stable for large |z|.
        let loss = (softplus(ze.clone().neg(), 1.0) + softplus(zp.clone(), 1.0)).mean();
        let alpha: Vec<f32> = (0..b * self.input_len).map(|_| self.rng.unit() as f32).collect();
        let alpha = tensor2(&alpha, b, self.input_len, &self.device);
        let mixed = xe * alpha.clone() + xp * alpha.neg().add_scalar(1.0);
        let (_, grad) = self.disc.input_gradient(mixed);
        let obs_grad = grad.slice([0..b, 0..self.demos.obs_len]);
        let norm = obs_grad.powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt();
        let grad_mag = norm.sub_scalar(1.0).powi_scalar(2).mean();
        (loss, grad_mag, sigmoid(ze), sigmoid(zp))
    }

    /// `num_epoch` passes over the rollout in batches of `batch_size` policy pairs, each
    /// with as many expert pairs.
    pub fn update(&mut self, ro: &Rollout, batch_size: usize, num_epoch: usize) -> anyhow::Result<GailLosses> {
        let len = ro.steps * ro.agents;
        let b = batch_size.min(len).max(1);
        // Sums stay on the device until the end: no readback per minibatch.
        let (mut sum_l, mut sum_g, mut last, mut n) = (None::<Tensor<1>>, None::<Tensor<1>>, None, 0);
        let add = |acc: &mut Option<Tensor<1>>, x: Tensor<1>| {
            *acc = Some(match acc.take() {
                Some(a) => a + x,
                None => x,
            })
        };
        for _ in 0..num_epoch {
            let order = self.rng.permutation(len);
            for idx in order.chunks_exact(b) {
                let xp = self.policy_inputs(ro, idx);
                let xe = self.expert_inputs(b);
                let (loss, grad_mag, de, dp) = self.losses(&xp, &xe);
                let total = loss.clone() + grad_mag.clone().mul_scalar(GRADIENT_PENALTY_WEIGHT);
                let grads = total.backward();
                self.disc = self.optim.step(self.learning_rate, self.disc.clone(), grads);
                add(&mut sum_l, loss.detach().inner());
                add(&mut sum_g, grad_mag.detach().inner());
                last = Some((de.detach().inner().mean(), dp.detach().inner().mean()));
                n += 1;
            }
        }
        let n = n.max(1) as f32;
        let mean = |acc: Option<Tensor<1>>| -> anyhow::Result<f32> {
            Ok(acc.map(scalar).transpose()?.unwrap_or(f32::NAN) / n)
        };
        let (expert_estimate, policy_estimate) = match last {
            Some((e, p)) => (scalar(e)?, scalar(p)?),
            None => (f32::NAN, f32::NAN),
        };
        Ok(GailLosses {
            loss: mean(sum_l)?,
            // Logged with its weight, as ML-Agents' "GAIL Grad Mag Loss" is.
            grad_mag_loss: GRADIENT_PENALTY_WEIGHT as f32 * mean(sum_g)?,
            expert_estimate,
            policy_estimate,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::device::DEFAULT_CPU;
    use crate::learn::nn::device::cpu_device;

    #[test]
    fn the_closed_form_input_gradient_matches_finite_differences_and_autodiff() {
        let device = cpu_device(DEFAULT_CPU);
        let (b, d_in) = (5, 7);
        let disc = Discriminator::new(d_in, 16, 3, &device);
        let mut rng = Rng::new(11);
        let x: Vec<f32> = (0..b * d_in).map(|_| rng.normal() as f32).collect();
        let (_, g) = disc.input_gradient(tensor2(&x, b, d_in, &device));
        let g = to_vec(g).unwrap();
        let d_of = |x: &[f32]| to_vec(sigmoid(disc.logits(tensor2(x, b, d_in, &device)))).unwrap();
        let h = 1e-2f32;
        for j in 0..d_in {
            let (mut up, mut down) = (x.clone(), x.clone());
            for r in 0..b {
                up[r * d_in + j] += h;
                down[r * d_in + j] -= h;
            }
            let (du, dd) = (d_of(&up), d_of(&down));
            for r in 0..b {
                let fd = (du[r] - dd[r]) / (2.0 * h);
                let cf = g[r * d_in + j];
                assert!(
                    (fd - cf).abs() < 2e-4 + 1e-2 * cf.abs(),
                    "row {r} input {j}: finite difference {fd}, closed form {cf}"
                );
            }
        }
        // burn's own first-order gradient of ΣD agrees too.
        let ad = device.clone().autodiff();
        let disc_ad = Discriminator::new(d_in, 16, 3, &ad);
        let xa = tensor2(&x, b, d_in, &ad).require_grad();
        let grads = sigmoid(disc_ad.logits(xa.clone())).sum().backward();
        let auto = to_vec(xa.grad(&grads).unwrap()).unwrap();
        for (a, c) in auto.iter().zip(&g) {
            assert!((a - c).abs() < 1e-5, "autodiff {a} vs closed form {c}");
        }
        // And the penalty built on it trains: its gradient reaches the weights.
        let (_, ga) = disc_ad.input_gradient(tensor2(&x, b, d_in, &ad));
        let pen = ga.powi_scalar(2).sum_dim(1).sqrt().sub_scalar(1.0).powi_scalar(2).mean();
        let grads = pen.backward();
        let gw = to_vec(disc_ad.l1.weight.val().grad(&grads).expect("penalty gradient reaches W1")).unwrap();
        assert!(gw.iter().any(|v| v.abs() > 0.0));
    }
}
