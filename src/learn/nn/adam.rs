//! Adam, its state keyed by parameter id. Like ML-Agents' torch optimizers, it does not
//! clip gradients.
//!
//! Written here rather than taken from burn-optim because a checkpoint must restore the
//! moments onto the training device: burn-optim's record loader materialises them on
//! `Device::default()`, which is the GPU whenever the wgpu feature is built, and fails on
//! a machine without one. The state is plain host data in [`AdamState`].

use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Gradients;
use std::collections::BTreeMap;

/// Hyperparameters (PyTorch's defaults but ε, which follows ML-Agents).
#[derive(Clone, Copy, Debug)]
pub struct AdamConfig {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig { beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

pub struct Adam {
    pub config: AdamConfig,
    pub steps: u64,
    m: BTreeMap<u64, Tensor<1>>,
    v: BTreeMap<u64, Tensor<1>>,
}

/// The host copy of the moments: (param id, m, v) per parameter.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct AdamState {
    pub steps: u64,
    pub moments: Vec<(u64, Vec<f32>, Vec<f32>)>,
}

impl Adam {
    pub fn new(config: AdamConfig) -> Self {
        Adam { config, steps: 0, m: BTreeMap::new(), v: BTreeMap::new() }
    }

    /// One step on the parameters of `module` that `grads` has a gradient for.
    pub fn step<M: Module>(&mut self, lr: f64, module: M, grads: Gradients) -> M {
        self.step_with(lr, module, [grads])
    }

    /// One step from the gradients of losses over disjoint parameter sets (the actor's and
    /// the critic's).
    pub fn step_with<M: Module, const K: usize>(&mut self, lr: f64, module: M, grads: [Gradients; K]) -> M {
        let grads = grads.map(|g| GradientsParams::from_grads(g, &module));
        self.step_params(lr, module, grads.into())
    }

    /// One step from gradient sets keyed by parameter, each parameter's gradient the sum
    /// of those the sets hold for it (the parts of one loss, each taken on its own copy
    /// of the parameters: [`fresh_leaves`]).
    pub fn step_params<M: Module>(&mut self, lr: f64, module: M, mut grads: Vec<GradientsParams>) -> M {
        self.steps += 1;
        module.map(&mut Update { adam: self, grads: &mut grads, lr })
    }

    pub fn state(&self) -> anyhow::Result<AdamState> {
        let mut moments = vec![];
        for (id, m) in &self.m {
            moments.push((*id, super::tensor::to_vec(m.clone())?, super::tensor::to_vec(self.v[id].clone())?));
        }
        Ok(AdamState { steps: self.steps, moments })
    }

    /// `device` may be the autodiff device; the moments live on its inner device.
    pub fn load(config: AdamConfig, state: &AdamState, device: &Device) -> Self {
        let device = &device.clone().inner();
        let mut a = Adam::new(config);
        a.steps = state.steps;
        for (id, m, v) in &state.moments {
            a.m.insert(*id, super::tensor::tensor1(m, device));
            a.v.insert(*id, super::tensor::tensor1(v, device));
        }
        a
    }
}

impl AdamState {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = crate::learn::data::binfile::Writer::default();
        w.u64(self.steps);
        w.u32(self.moments.len() as u32);
        for (id, m, v) in &self.moments {
            w.u64(*id);
            w.u32(m.len() as u32);
            w.f32s(m);
            w.f32s(v);
        }
        w.bytes
    }

    pub fn from_bytes(bytes: &[u8], what: &str) -> anyhow::Result<AdamState> {
        let mut r = crate::learn::data::binfile::Reader::new(bytes, what);
        let steps = r.u64("optimizer steps")?;
        let n = r.u32("parameter count")?;
        let mut moments = vec![];
        for _ in 0..n {
            let id = r.u64("parameter id")?;
            let len = r.u32("moment length")? as usize;
            moments.push((id, r.f32s(len, "first moment")?, r.f32s(len, "second moment")?));
        }
        anyhow::ensure!(r.at == bytes.len(), "{what} is corrupted: trailing bytes after the optimizer state");
        Ok(AdamState { steps, moments })
    }
}

struct Update<'a> {
    adam: &'a mut Adam,
    grads: &'a mut [GradientsParams],
    lr: f64,
}

impl ModuleMapper for Update<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let mut held = self.grads.iter_mut().filter_map(|g| g.remove::<D>(id));
        let Some(first) = held.next() else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        let grad = held.fold(first, |sum, g| sum + g);
        let c = self.adam.config;
        let t = self.adam.steps as i32;
        let shape = tensor.shape();
        let n = shape.num_elements();
        let key = id_key(id);
        let g = grad.reshape([n]);
        let device = g.device();
        let m = self.adam.m.remove(&key).unwrap_or_else(|| Tensor::zeros([n], &device));
        let v = self.adam.v.remove(&key).unwrap_or_else(|| Tensor::zeros([n], &device));
        let m = m.mul_scalar(c.beta1) + g.clone().mul_scalar(1.0 - c.beta1);
        let v = v.mul_scalar(c.beta2) + g.powi_scalar(2).mul_scalar(1.0 - c.beta2);
        let m_hat = m.clone().div_scalar(1.0 - c.beta1.powi(t));
        let v_hat = v.clone().div_scalar(1.0 - c.beta2.powi(t));
        let step = (m_hat / v_hat.sqrt().add_scalar(c.eps)).mul_scalar(self.lr);
        self.adam.m.insert(key, m);
        self.adam.v.insert(key, v);
        let require_grad = tensor.is_require_grad();
        let updated = tensor.inner() - step.reshape(shape);
        let mut updated = Tensor::from_inner(updated);
        if require_grad {
            updated = updated.require_grad();
        }
        Param::from_mapped_value(id, updated, mapper)
    }
}

fn id_key(id: ParamId) -> u64 {
    id.val()
}

/// `module` with every trained parameter a new autodiff leaf of the same value and
/// [`ParamId`]. burn's autodiff keeps the graphs of losses that share a node under one
/// lock, so two parts of one loss computed on the same parameters run one after the
/// other; on separate leaves they run on two threads, and their gradients, keyed by
/// parameter, sum to the whole loss's ([`Adam::step_params`]).
pub fn fresh_leaves<M: Module>(module: M) -> M {
    struct Leaves;
    impl ModuleMapper for Leaves {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (id, tensor, mapper) = param.consume();
            let leaf = if tensor.is_require_grad() { tensor.detach().require_grad() } else { tensor };
            Param::from_mapped_value(id, leaf, mapper)
        }
    }
    module.map(&mut Leaves)
}
