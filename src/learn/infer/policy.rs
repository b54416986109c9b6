//! Inference: a trained network choosing every lifter's action, and the policy file a run
//! leaves behind (`runs/R/policy.bin`).

use crate::learn::data::binfile::{read_sections, write_atomic, write_sections};
use crate::learn::nn::model::{
    ActorCritic, Memory, NetworkConfig, from_json_with_network_defaults, mask_rows, probabilities,
};
use crate::learn::nn::rand::Rng;
use crate::learn::nn::tensor::{tensor2, to_vec};
use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use std::path::Path;

const MAGIC: &[u8; 8] = b"LFTRPLCY";
const VERSION: u32 = 1;

/// How actions are chosen from the policy's distribution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Draw from the distribution (training, and ML-Agents' default inference).
    Sample,
    /// The most likely action (the Gaussian mean for continuous actions).
    Greedy,
}

/// One step's decisions for a batch of agents.
#[derive(Clone, Debug, Default)]
pub struct Decision {
    /// Discrete action per agent.
    pub actions: Vec<u32>,
    /// Continuous: the sampled action per agent (unclipped; the simulator clamps).
    pub actions_continuous: Vec<f32>,
    /// Log-probability of each chosen action.
    pub logp: Vec<f32>,
    /// `heads` values per agent (empty unless asked for).
    pub values: Vec<f32>,
}

/// A network on an inference device.
#[derive(Clone, Debug)]
pub struct Policy {
    pub config: NetworkConfig,
    pub model: ActorCritic,
    pub device: Device,
}

impl Policy {
    pub fn new(config: NetworkConfig, model: ActorCritic) -> Self {
        let model = model.valid();
        let device = model.policy_head.weight.val().device();
        Policy { config, model, device }
    }

    /// Decides for `obs.len() / obs_len` agents. With memory, returns the next memory. A
    /// policy that masks unsafe moves needs each agent's `unsafe_moves` bits; others
    /// ignore them.
    pub fn act(
        &self,
        obs: &[f32],
        unsafe_moves: Option<&[u32]>,
        mem: Option<&Memory>,
        rng: &mut Rng,
        mode: Mode,
        with_values: bool,
    ) -> anyhow::Result<(Decision, Option<Memory>)> {
        let c = &self.config;
        anyhow::ensure!(c.memory_size == 0 || mem.is_some(), "a recurrent policy needs its memory to act");
        let n = obs.len() / c.obs_len;
        let x = tensor2(obs, n, c.obs_len, &self.device);
        let (out, values, mem) = if with_values {
            let (out, v, mem) = self.model.step(x, mem);
            (out, to_vec(v)?, mem)
        } else {
            let (out, state) = self.model.policy_out(x.clone(), mem);
            // The critic's memory must advance too, or it would lag the actor's.
            let mem = match (state, mem) {
                (Some((ah, ac)), Some(m)) => {
                    let (_, cs) = self.model.values(x, Some(m));
                    let (ch, cc) = cs.expect("recurrent critic");
                    Some([ah, ac, ch, cc])
                }
                _ => None,
            };
            (out, vec![], mem)
        };
        let out = self.masked(out, unsafe_moves)?;
        let mut d = Decision { values, ..Decision::default() };
        if c.continuous {
            let mean = to_vec(out)?;
            let log_std = to_vec(self.model.log_std.as_ref().expect("continuous head").val())?;
            d.actions_continuous = vec![0.0; n * c.action_dim];
            d.logp = vec![0.0; n];
            let half_log_tau = 0.5 * std::f64::consts::TAU.ln();
            for i in 0..n {
                let mut lp = 0.0f64;
                for j in 0..c.action_dim {
                    let z = match mode {
                        Mode::Sample => rng.normal(),
                        Mode::Greedy => 0.0,
                    };
                    let ls = log_std[j] as f64;
                    d.actions_continuous[i * c.action_dim + j] =
                        (mean[i * c.action_dim + j] as f64 + ls.exp() * z) as f32;
                    lp += -0.5 * z * z - ls - half_log_tau;
                }
                d.logp[i] = lp as f32;
            }
        } else {
            let probs = probabilities(out)?;
            d.actions = Vec::with_capacity(n);
            d.logp = Vec::with_capacity(n);
            for row in probs.chunks(c.action_dim) {
                let a = match mode {
                    Mode::Sample => rng.categorical(row),
                    Mode::Greedy => row.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|x| x.0).unwrap_or(0),
                };
                d.actions.push(a as u32);
                d.logp.push(row[a].max(1e-12).ln());
            }
        }
        Ok((d, mem))
    }

    /// Whether this policy takes the environment's `unsafe_moves` into account.
    pub fn masks_moves(&self) -> bool {
        self.config.mask_unsafe_moves && !self.config.continuous
    }

    /// The logits `out` with the unsafe moves masked, for a policy that masks them.
    fn masked(&self, out: Tensor<2>, unsafe_moves: Option<&[u32]>) -> anyhow::Result<Tensor<2>> {
        if !self.masks_moves() {
            return Ok(out);
        }
        let bits = unsafe_moves
            .ok_or_else(|| anyhow::anyhow!("the policy masks unsafe moves, but no mask came with the observations"))?;
        let [n, dim] = out.dims();
        anyhow::ensure!(bits.len() == n, "{} move masks for {n} agents", bits.len());
        Ok(out + tensor2(&mask_rows(bits, dim), n, dim, &self.device))
    }

    /// The environment's `unsafe_moves` bits when this policy uses them.
    pub fn unsafe_moves(&self, env: &mut dyn crate::sim::vecenv::VecEnv) -> anyhow::Result<Option<Vec<u32>>> {
        if !self.masks_moves() {
            return Ok(None);
        }
        Ok(Some(env.fields(&[crate::sim::state::Field::UnsafeMoves])?.unsafe_moves.clone()))
    }

    /// Zeroes the memory rows of agents whose episode just ended.
    pub fn reset_memory(&self, mem: Memory, ended: &[bool]) -> Memory {
        if !ended.iter().any(|&e| e) {
            return mem;
        }
        let keep: Vec<f32> = ended.iter().map(|&e| if e { 0.0 } else { 1.0 }).collect();
        let keep = tensor2(&keep, ended.len(), 1, &self.device);
        mem.map(|m| m * keep.clone())
    }

    /// Whether `s` has the observation and action shapes this policy was trained on.
    pub fn check_fits(&self, s: &crate::sim::scenario::Scenario) -> anyhow::Result<()> {
        let c = &self.config;
        anyhow::ensure!(
            c.obs_len == s.obs_len() && c.action_dim == s.action_dim() && c.continuous == (s.params.continuous != 0),
            "the policy takes {} observation floats and {} actions; scenario `{}` has {} and {}",
            c.obs_len,
            c.action_dim,
            s.config.name,
            s.obs_len(),
            s.action_dim()
        );
        Ok(())
    }

    pub fn to_bytes(&self, scenario: &str) -> anyhow::Result<Vec<u8>> {
        let record =
            self.model.clone().into_record().into_bytes().map_err(|e| anyhow::anyhow!("saving the policy: {e}"))?;
        let meta = serde_json::to_vec(&PolicyMeta { network: self.config.clone(), scenario: scenario.to_string() })?;
        Ok(write_sections(MAGIC, VERSION, &[("meta", meta), ("model", record.to_vec())]))
    }

    pub fn save(&self, path: &Path, scenario: &str) -> anyhow::Result<()> {
        write_atomic(path, &self.to_bytes(scenario)?)
    }

    /// Loads a policy file onto `device`; returns it and the scenario it was trained on.
    pub fn from_bytes(bytes: &[u8], what: &str, device: &Device) -> anyhow::Result<(Policy, String)> {
        let sections = read_sections(bytes, MAGIC, VERSION, what)?;
        let get = |name: &str| {
            sections
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, b)| b.clone())
                .ok_or_else(|| anyhow::anyhow!("{what} is corrupted: no `{name}` section"))
        };
        let meta: PolicyMeta = from_json_with_network_defaults(&get("meta")?)
            .map_err(|e| anyhow::anyhow!("{what} is corrupted: bad metadata: {e}"))?;
        let model = load_module(ActorCritic::new(&meta.network, device)?, &get("model")?, what)?;
        Ok((Policy::new(meta.network, model), meta.scenario))
    }

    pub fn load(path: &Path, device: &Device) -> anyhow::Result<(Policy, String)> {
        let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("cannot read policy {}: {e}", path.display()))?;
        Policy::from_bytes(&bytes, &format!("policy {}", path.display()), device)
    }
}

#[derive(serde::Serialize, serde::Deserialize)]
struct PolicyMeta {
    network: NetworkConfig,
    scenario: String,
}

/// A module's parameters as burnpack bytes.
pub fn module_bytes<M: Module>(m: &M) -> anyhow::Result<Vec<u8>> {
    Ok(m.clone().into_record().into_bytes().map_err(|e| anyhow::anyhow!("saving a network: {e}"))?.to_vec())
}

/// Loads burnpack bytes into a freshly built module of the same shape.
pub fn load_module<M: Module>(fresh: M, bytes: &[u8], what: &str) -> anyhow::Result<M> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| anyhow::anyhow!("{what} is corrupted: {e}"))?;
    fresh.try_load_record(record).map_err(|e| anyhow::anyhow!("{what} does not fit its network: {e}"))
}

/// A trained policy driving every lifter of an environment (`eval`, `simulate`,
/// `render`): it reads the observations, keeps its memory across steps and forgets it
/// where an episode ended.
pub struct PolicyActor<'a> {
    policy: &'a Policy,
    mode: Mode,
    rng: Rng,
    memory: Option<Memory>,
    /// The memory after the last decision, committed once the step has run.
    next: Option<Memory>,
    decision: Decision,
}

impl<'a> PolicyActor<'a> {
    pub fn new(policy: &'a Policy, mode: Mode, agents: usize, seed: u64) -> Self {
        let memory = policy.model.zero_memory(agents, &policy.device);
        PolicyActor { policy, mode, rng: Rng::new(seed), memory, next: None, decision: Decision::default() }
    }
}

impl crate::env::Actor for PolicyActor<'_> {
    fn act(
        &mut self,
        env: &mut dyn crate::sim::vecenv::VecEnv,
        _t: u32,
    ) -> anyhow::Result<crate::sim::vecenv::Actions<'_>> {
        use crate::sim::vecenv::Actions;
        let masks = self.policy.unsafe_moves(env)?;
        let (d, next) = self.policy.act(
            env.observations()?,
            masks.as_deref(),
            self.memory.as_ref(),
            &mut self.rng,
            self.mode,
            false,
        )?;
        self.decision = d;
        self.next = next;
        Ok(if self.policy.config.continuous {
            Actions::Continuous(&self.decision.actions_continuous)
        } else {
            Actions::Discrete(&self.decision.actions)
        })
    }

    fn stepped(&mut self, env: &mut dyn crate::sim::vecenv::VecEnv) -> anyhow::Result<()> {
        let n = env.lifters();
        let dones = env.dones()?;
        let ended: Vec<bool> = (0..dones.len() * n).map(|a| dones[a / n] != 0).collect();
        self.memory = self.next.take().map(|m| self.policy.reset_memory(m, &ended));
        Ok(())
    }
}
