//! The PPO rollout of `--backend gpu`, kept on the device. The simulator's buffers and
//! burn's tensors live on one wgpu device and queue (`learn::nn::device`), so one step is
//! device-to-device copies and kernels, with nothing read back:
//!
//! 1. the simulator's observation buffers (one per chunk of factories) are copied into
//!    this step's rows of a rollout-long tensor that burn allocated (`StepColumns`; the
//!    observations' in blocks of whole steps, each within one storage binding,
//!    `learn::rollout::row_blocks`);
//! 2. the policy and value networks run on it (the LSTM memory, if any, stays a tensor);
//! 3. actions are sampled with tensor ops ([`sample`]): the inverse CDF of the
//!    categorical against a uniform from `Tensor::random` (what `Rng::categorical` does
//!    on the host), or mean + σ·N(0, 1) for continuous actions;
//! 4. the action tensor is copied into the simulator's action buffers and the step
//!    kernels run after the copy, in one submission ([`step`]);
//! 5. the rewards, the factory clocks (whose `done` word marks an episode end) and the
//!    next observations are copied into their rollout-long tensors.
//!
//! The outputs of burn's own kernels (log-probabilities, values, actions) are
//! concatenated at the rollout's end. The host reads back what its
//! statistics and checks read: the actions (checked against the action range), the
//! rewards and the clocks, and the stats buffer for the bricks delivered. The rest
//! (observations, log-probabilities, values, the LSTM memories at sequence starts, the
//! `unsafe_moves` bits) stays on the device as [`DeviceRollout`], where the update
//! computes the advantages (`super::gae_tensors`) and selects its minibatches
//! (`Tensor::select`). When something on the host reads the observations
//! (`obs_on_host`), the whole rollout is also read back into the host's fields
//! (`Rollout::read_back`), and the update still reads its columns on the device.
//!
//! # Reaching the buffer behind a tensor
//!
//! A float or int tensor on the wgpu device is, under burn's dispatch, a fusion tensor
//! over the cubecl backend (`burn::backend::Cube` = `Fusion<CubeBackend>`).
//! `Tensor::try_into_primitive::<Cube>` gives the fusion tensor, the fusion client's
//! `resolve_tensor_*` runs the operations queued for it and gives the `CubeTensor`
//! (compute client + memory handle), and `ComputeClient::get_resource` gives the wgpu
//! buffer, offset and size of that memory, pinned while the resource is held. burn has no
//! API to adopt a buffer we allocated, so every exchange is a `copy_buffer_to_buffer`
//! between a simulator buffer and a tensor that burn allocated.
//!
//! # Ordering
//!
//! burn's runtime and the simulator submit to the same `wgpu::Queue`, and a queue runs
//! submissions in order, so the only rule is to submit in the order the work must run:
//!
//! - before we submit a copy that reads or writes a tensor's memory, burn must have
//!   submitted every kernel recorded before it: the ones that computed the tensor (for a
//!   read), and, for a write into fresh memory, the ones that used that memory before it
//!   was handed to this tensor, which would otherwise run after our copy and see or
//!   clobber it. `resolve_tensor_*` turns the fusion queue into cubecl work,
//!   `get_resource` records it, and `Pinned::of` then calls `ComputeClient::flush`,
//!   which submits it;
//! - a kernel of burn's that reads a tensor we wrote is recorded after our copy was
//!   submitted (we submit before returning the tensor), so it runs after it;
//! - a tensor we write into is one we just made with `Tensor::empty`, and we keep a
//!   handle to it (the resolved clone and the tensor itself) until our last copy into it
//!   is submitted, so its memory is not handed to another tensor meanwhile, and burn
//!   never sees it uniquely held (which would let it write an op's output in place);
//! - a rollout-long tensor is written a step's rows at a time, and burn gets step `t`'s
//!   rows (a view, `narrow`) only after their copy is submitted; its kernels read only
//!   rows already written, and our later copies write only rows it has not been given,
//!   so neither can race the other.

use super::Ppo;
use crate::gpu::GpuVecEnv;
use crate::learn::infer::policy::Policy;
use crate::learn::nn::model::{Memory, mask_logits};
use crate::learn::nn::tensor::{to_ints, to_vec};
use crate::learn::rollout::row_blocks::{RowBlocks, steps_per_block};
use crate::learn::rollout::{Collector, DeviceRollout, Rollout};
use crate::sim::layout::Clock;
use crate::sim::state::Field;
use crate::sim::vecenv::{Actions, VecEnv, validate_actions};
use anyhow::Context as _;
use burn::backend::Cube;
use burn::backend::TensorMetadata as _;
use burn::backend::wgpu::{AutoCompiler, CubeBackend, CubeTensor};
use burn::cubecl::wgpu::WgpuServer;
use burn::prelude::*;
use burn::tensor::activation::softmax;
use burn::tensor::{DType, Distribution, FloatDType, IntDType, TensorCreationOptions};

/// A tensor's memory on the shared device, pinned: while this lives, burn neither frees
/// nor moves nor hands out that memory.
pub struct Pinned {
    pub buffer: wgpu::Buffer,
    /// Where the tensor's bytes start in `buffer`.
    pub offset: u64,
    /// The tensor's bytes (elements × element size).
    pub size: u64,
    /// The cubecl resource (the pin) and the resolved tensor (a handle on the memory).
    _keep: Box<dyn std::any::Any>,
}

impl Pinned {
    fn of(cube: CubeTensor, what: &str) -> anyhow::Result<Self> {
        anyhow::ensure!(cube.is_contiguous(), "{what}: the tensor is not laid out contiguously");
        let size = (cube.shape().num_elements() * cube.elem_size()) as u64;
        let resource = cube
            .client
            .get_resource::<WgpuServer<AutoCompiler>>(cube.handle.clone())
            .map_err(|e| anyhow::anyhow!("{what}: burn's wgpu memory is out of reach: {e}"))?;
        // Everything burn recorded so far goes to the queue before anything we submit.
        cube.client.flush().map_err(|e| anyhow::anyhow!("{what}: {e}"))?;
        let r = resource.resource();
        anyhow::ensure!(r.size >= size, "{what}: the tensor's memory holds {} bytes, not {size}", r.size);
        Ok(Pinned { buffer: r.buffer.clone(), offset: r.offset, size, _keep: Box::new((resource, cube)) })
    }

    /// The memory of a float tensor on the wgpu device (the tensor itself stays usable).
    pub fn float<const D: usize>(t: &Tensor<D>, what: &str) -> anyhow::Result<Self> {
        // A clone, so that fusion sees the tensor as shared and keeps its memory.
        let f = t
            .clone()
            .try_into_primitive::<Cube>()
            .map_err(|e| anyhow::anyhow!("{what}: not a tensor of burn's GPU backend ({e:?})"))?;
        let cube = f.client.clone().resolve_tensor_float::<CubeBackend>(f);
        Self::of(cube, what)
    }

    /// The memory of an int tensor on the wgpu device (the tensor itself stays usable).
    pub fn int<const D: usize>(t: &Tensor<D, Int>, what: &str) -> anyhow::Result<Self> {
        let f = t
            .clone()
            .try_into_primitive::<Cube>()
            .map_err(|e| anyhow::anyhow!("{what}: not a tensor of burn's GPU backend ({e:?})"))?;
        let cube = f.client.clone().resolve_tensor_int::<CubeBackend>(f);
        Self::of(cube, what)
    }
}

/// A fresh f32 tensor of `shape` and its pinned memory, to copy into. Left uninitialised
/// (`Tensor::empty`): the copy overwrites all of it, and a zero fill of the observations
/// at 65 536 factories would be 247 MB written every step for nothing.
fn float_target<const D: usize>(shape: [usize; D], device: &Device, what: &str) -> anyhow::Result<(Tensor<D>, Pinned)> {
    let t = Tensor::<D>::empty(shape, TensorCreationOptions::new(device.clone()).with_dtype(DType::F32));
    let p = Pinned::float(&t, what)?;
    Ok((t, p))
}

/// A fresh i32 tensor of `shape` and its pinned memory, to copy into (uninitialised, as
/// [`float_target`]).
fn int_target<const D: usize>(
    shape: [usize; D],
    device: &Device,
    what: &str,
) -> anyhow::Result<(Tensor<D, Int>, Pinned)> {
    let t = Tensor::<D, Int>::empty(shape, TensorCreationOptions::new(device.clone()).with_dtype(DType::I32));
    let p = Pinned::int(&t, what)?;
    Ok((t, p))
}

/// Where a copy out of the simulator lands: `size` bytes from `offset` of `buffer`, inside
/// a pinned tensor's memory.
#[derive(Clone, Copy)]
struct Slot<'a> {
    buffer: &'a wgpu::Buffer,
    offset: u64,
    size: u64,
}

impl Pinned {
    /// All of the tensor's memory.
    fn whole(&self) -> Slot<'_> {
        Slot { buffer: &self.buffer, offset: self.offset, size: self.size }
    }

    /// Part `t` of `parts` equal parts of the tensor's memory (step `t` of a rollout-long
    /// tensor).
    fn part(&self, t: usize, parts: usize) -> Slot<'_> {
        let size = self.size / parts as u64;
        Slot { buffer: &self.buffer, offset: self.offset + size * t as u64, size }
    }
}

/// Copies the simulator's buffers into the slots, in one submission.
fn copy_out(env: &GpuVecEnv, copies: &[(Field, Slot<'_>)]) -> anyhow::Result<()> {
    let ctx = env.context();
    let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("to tensors") });
    for &(b, dst) in copies {
        let want = env.buffer_bytes(b);
        anyhow::ensure!(
            dst.size == want,
            "the `{}` tensor holds {} bytes, the simulator's buffers {want}",
            b.name(),
            dst.size
        );
        env.encode_copy_out(&mut enc, b, dst.buffer, dst.offset);
    }
    // Submitted before the tensors are handed to burn, so its kernels that read them
    // are submitted (and run) after the copies.
    ctx.queue.submit([enc.finish()]);
    ctx.take_error()
}

/// The simulator's current observations as an `[agents, obs_len]` tensor on `device`,
/// copied on the GPU.
pub fn observations(env: &GpuVecEnv, device: &Device) -> anyhow::Result<Tensor<2>> {
    let n = env.factories() * env.lifters();
    let (obs, p) = float_target([n, env.scenario().obs_len()], device, "observations")?;
    copy_out(env, &[(Field::Obs, p.whole())])?;
    Ok(obs)
}

/// u32 words of one factory's `Clock`, and the index of its `done` word.
const CLOCK_WORDS: usize = size_of::<Clock>() / 4;
const DONE_WORD: usize = std::mem::offset_of!(Clock, done) / 4;

/// The rollout-long tensors that the simulator's fields are copied into, a step's rows
/// at a time: no tensor per step and no concatenation at the end (which made a second
/// copy of the rollout's observations: 15.8 GB more at 65 536 factories with sequences
/// of 64).
/// Step `t`'s rows are rows `t · rows..(t + 1) · rows`, as `Tensor::cat` laid them out.
struct StepColumns {
    steps: usize,
    /// `[steps · agents, obs_len]`, in blocks of whole steps: the observations each step's
    /// actions were chosen on; one pin per block.
    obs: RowBlocks,
    obs_pins: Vec<Pinned>,
    agents: usize,
    /// `[steps · agents]`: the rewards of each step.
    rewards: (Tensor<1>, Pinned),
    /// `[steps · factories, CLOCK_WORDS]`: the clocks after each step (episode ends).
    clocks: (Tensor<2, Int>, Pinned),
    /// `[steps · agents]`: the `unsafe_moves` bits each step's actions were masked by.
    unsafe_moves: Option<(Tensor<1, Int>, Pinned)>,
}

impl StepColumns {
    /// The columns, with the simulator's current observations in step 0's rows (the end
    /// of each step copies the next ones).
    fn new(env: &GpuVecEnv, steps: usize, masks: bool, largest: u64, device: &Device) -> anyhow::Result<Self> {
        let (f, n, ol) = (env.factories(), env.factories() * env.lifters(), env.scenario().obs_len());
        let block_steps = steps_per_block(steps, n, ol * size_of::<f32>(), largest);
        let (blocks, obs_pins): (Vec<_>, Vec<_>) = (0..steps.div_ceil(block_steps))
            .map(|b| float_target([block_steps.min(steps - b * block_steps) * n, ol], device, "observations"))
            .collect::<anyhow::Result<Vec<_>>>()?
            .into_iter()
            .unzip();
        let columns = StepColumns {
            steps,
            obs: RowBlocks::from_blocks(blocks),
            obs_pins,
            agents: n,
            rewards: float_target([steps * n], device, "rewards")?,
            clocks: int_target([steps * f, CLOCK_WORDS], device, "clocks")?,
            unsafe_moves: if masks { Some(int_target([steps * n], device, "unsafe moves")?) } else { None },
        };
        copy_out(env, &[(Field::Obs, columns.obs_slot(0))])?;
        Ok(columns)
    }

    /// Where step `t`'s observations go.
    fn obs_slot(&self, t: usize) -> Slot<'_> {
        let block_steps = self.obs.block_rows() / self.agents;
        let b = t / block_steps;
        self.obs_pins[b].part(t % block_steps, self.obs.blocks()[b].dims()[0] / self.agents)
    }

    /// Step `t`'s rows of a column.
    fn rows<const D: usize, K: burn::tensor::kind::Basic>(&self, column: &Tensor<D, K>, t: usize) -> Tensor<D, K> {
        let rows = column.dims()[0] / self.steps;
        column.clone().narrow(0, t * rows, rows)
    }

    /// Before step `t`'s policy, for a policy that masks: the `unsafe_moves` bits.
    fn copy_unsafe_moves(&self, env: &GpuVecEnv, t: usize) -> anyhow::Result<()> {
        match &self.unsafe_moves {
            Some((_, p)) => copy_out(env, &[(Field::UnsafeMoves, p.part(t, self.steps))]),
            None => Ok(()),
        }
    }

    /// After step `t`: its rewards and clocks, and the next observations, into step
    /// `t + 1`'s rows or, after the last step, into `last_obs`.
    fn after_step(&self, env: &GpuVecEnv, t: usize, last_obs: &Pinned) -> anyhow::Result<()> {
        let next = if t + 1 < self.steps { self.obs_slot(t + 1) } else { last_obs.whole() };
        copy_out(
            env,
            &[
                (Field::DecisionReward, self.rewards.1.part(t, self.steps)),
                (Field::Clock, self.clocks.1.part(t, self.steps)),
                (Field::Obs, next),
            ],
        )
    }
}

/// Actions sampled on the device, one row per agent.
pub enum SampledActions {
    /// `[agents, 1]` i32 indices into the discrete actions.
    Discrete(Tensor<2, Int>),
    /// `[agents, action_dim]` f32 values (unclipped; the simulator clamps).
    Continuous(Tensor<2>),
}

pub struct Sampled {
    pub actions: SampledActions,
    /// `[agents]`: the log-probability of each sampled action.
    pub logp: Tensor<1>,
}

/// Draws one action per row of the policy output `out` (logits, or Gaussian means),
/// on the device, from burn's device random numbers (`Device::seed` makes them
/// reproducible).
pub fn sample(policy: &Policy, out: Tensor<2>) -> Sampled {
    let [n, dim] = out.dims();
    let device = out.device();
    match &policy.model.log_std {
        None => {
            let probs = softmax(out, 1);
            let cdf = probs.clone().cumsum(1);
            // As `Rng::categorical`: u uniform over [0, total mass); the action is the
            // first whose cumulative mass exceeds u, i.e. the count of those at or below
            // it. The clamp covers u rounding up to the total.
            let total = cdf.clone().slice([0..n, dim - 1..dim]);
            let u = Tensor::<2>::random([n, 1], Distribution::Default, &device) * total;
            let a =
                cdf.lower_equal(u.repeat_dim(1, dim)).int().sum_dim(1).clamp_max(dim as i64 - 1).cast(IntDType::I32);
            let logp = probs.gather(1, a.clone()).clamp_min(1e-12).log().reshape([n]);
            Sampled { actions: SampledActions::Discrete(a), logp }
        }
        Some(log_std) => {
            let log_std = log_std.val().unsqueeze_dim::<2>(0).repeat_dim(0, n);
            let z = Tensor::<2>::random([n, dim], Distribution::Normal(0.0, 1.0), &device);
            let actions = (out + log_std.clone().exp() * z.clone()).cast(FloatDType::F32);
            let half_log_tau = 0.5 * std::f64::consts::TAU.ln();
            let logp = (z.powi_scalar(2).mul_scalar(-0.5) - log_std)
                .sum_dim(1)
                .sub_scalar(half_log_tau * dim as f64)
                .reshape([n]);
            Sampled { actions: SampledActions::Continuous(actions), logp }
        }
    }
}

/// Steps the simulator with actions sampled on the device: the action tensor is copied
/// into its action buffers and the step kernels run after the copy (one submission).
pub fn step(env: &mut GpuVecEnv, actions: &SampledActions) -> anyhow::Result<()> {
    // Resolving the action tensor submits the kernels that sampled it first.
    let p = match actions {
        SampledActions::Discrete(a) => Pinned::int(a, "actions")?,
        SampledActions::Continuous(a) => Pinned::float(a, "actions")?,
    };
    let want = env.buffer_bytes(Field::Actions);
    anyhow::ensure!(p.size == want, "the action tensor holds {} bytes, the simulator's action buffers {want}", p.size);
    env.step_with_device_actions(&p.buffer, p.offset)
}

/// 1 where a factory's episode goes on, 0 where it ended in the last step, per agent:
/// `[agents, 1]`, to zero the LSTM memory of agents starting a new episode.
fn keep_memory(clocks: Tensor<2, Int>, lifters: usize) -> Tensor<2> {
    let [f, _] = clocks.dims();
    let done = clocks.slice([0..f, DONE_WORD..DONE_WORD + 1]).float();
    done.neg().add_scalar(1.0).repeat_dim(1, lifters).reshape([f * lifters, 1])
}

/// One PPO rollout (what `Ppo::collect` does on the host), on the device: the same
/// rollout layout, statistics and collector state, with one readback at the end. Its
/// steps run on the device (`steps_on_device`), step for step as `Ppo::collect`'s on the
/// host; then the host reads what it checks and books.
///
/// `obs_on_host`: also read the rollout back into the host's fields ([`Rollout::obs`] and
/// the rest), for whatever reads the observations on the host (the normaliser, GAIL,
/// curiosity, shaping); without it they are only on the device, in [`Rollout::device`].
pub fn collect(ppo: &mut Ppo, env: &mut GpuVecEnv, col: &mut Collector, obs_on_host: bool) -> anyhow::Result<Rollout> {
    let policy = ppo.policy();
    let device = policy.device.clone();
    let (f, lifters) = (env.factories(), env.lifters());
    let n = f * lifters;
    let steps = ppo.rollout_steps(n);
    ppo.ensure_tensors_fit(f, lifters)?;
    let c = ppo.network.clone();
    // The device's random numbers, drawn from the trainer's seeded stream: a run is
    // reproducible from its seed, as on the host.
    device.seed(ppo.rng.next_u64());
    let masks = policy.masks_moves();
    let columns = StepColumns::new(env, steps, masks, ppo.limits.largest_tensor, &device)?;
    let (last_obs, last_obs_pin) = float_target([n, env.scenario().obs_len()], &device, "observations")?;
    let outputs = steps_on_device(&policy, ppo.sequence_length, env, col, &columns, &last_obs_pin)?;
    // Every copy into the columns is submitted: their pins can go.
    let StepColumns {
        obs, obs_pins, rewards: (rewards, rewards_pin), clocks: (clocks, clocks_pin), unsafe_moves, ..
    } = columns;
    let unsafe_moves = unsafe_moves.map(|(bits, _pin)| bits);
    drop((last_obs_pin, obs_pins, rewards_pin, clocks_pin));
    let (_, last_values, _) = policy.model.step(last_obs.clone(), col.memory.as_ref());

    // What the host reads in any case: the actions (checked), the rewards and the
    // episode ends (the statistics).
    let mut ro = Rollout::empty(steps, n, &c);
    let actions = read_actions(&mut ro, outputs.continuous, outputs.discrete, &device)?;
    check_actions(env, &ro)?;
    let (logp, values) = (Tensor::cat(outputs.logp, 0), Tensor::cat(outputs.values, 0));
    let seq_memory = seq_memory_rows(outputs.seq_mem);
    ro.device = Some(DeviceRollout { obs, actions, logp, values, last_values, last_obs, unsafe_moves, seq_memory });
    if obs_on_host {
        ro.read_back()?;
    }
    book_steps(ppo, &mut ro, col, rewards, clocks, lifters)?;
    col.finish_rollout((steps * n) as u64, env)?;
    Ok(ro)
}

/// Per step, the outputs of burn's own kernels, concatenated at the end of the rollout,
/// and the LSTM memory at each sequence start.
#[derive(Default)]
struct StepOutputs {
    values: Vec<Tensor<2>>,
    continuous: Vec<Tensor<2>>,
    discrete: Vec<Tensor<2, Int>>,
    logp: Vec<Tensor<1>>,
    seq_mem: Vec<Memory>,
}

/// The rollout's steps, each the module docs' five: the policy acts on the observations
/// where they landed in `columns`, the simulator steps on the actions sampled on the
/// device, and what the step made lands in `columns` (after the last step, the
/// observations in `last_obs`). The LSTM memory stays in `col`, zeroed where an episode
/// ended.
fn steps_on_device(
    policy: &Policy,
    sequence_length: usize,
    env: &mut GpuVecEnv,
    col: &mut Collector,
    columns: &StepColumns,
    last_obs: &Pinned,
) -> anyhow::Result<StepOutputs> {
    let (n, lifters, action_dim) = (columns.agents, env.lifters(), policy.config.action_dim);
    let mut outputs = StepOutputs::default();
    for t in 0..columns.steps {
        if t % sequence_length == 0
            && let Some(m) = &col.memory
        {
            outputs.seq_mem.push(m.clone());
        }
        columns.copy_unsafe_moves(env, t)?;
        let (out, values, mem) = policy.model.step(columns.obs.narrow(t * n, n), col.memory.as_ref());
        let out = match &columns.unsafe_moves {
            Some((bits, _)) => out + mask_logits(columns.rows(bits, t), action_dim),
            None => out,
        };
        let s = sample(policy, out);
        step(env, &s.actions)?;
        columns.after_step(env, t, last_obs)?;
        col.memory = mem.map(|m| {
            let keep = keep_memory(columns.rows(&columns.clocks.0, t), lifters);
            m.map(|x| x * keep.clone())
        });
        match s.actions {
            SampledActions::Discrete(a) => outputs.discrete.push(a),
            SampledActions::Continuous(a) => outputs.continuous.push(a),
        }
        outputs.logp.push(s.logp);
        outputs.values.push(values);
    }
    Ok(outputs)
}

/// The sampled actions read back into `ro` (what the statistics and [`check_actions`]
/// read), and as the policy head's rows on the device, `[rows, action_dim]`: one-hot, or
/// the continuous values.
fn read_actions(
    ro: &mut Rollout,
    continuous: Vec<Tensor<2>>,
    discrete: Vec<Tensor<2, Int>>,
    device: &Device,
) -> anyhow::Result<Tensor<2>> {
    if ro.continuous {
        let a = Tensor::cat(continuous, 0);
        ro.actions_continuous = to_vec(a.clone())?;
        Ok(a)
    } else {
        let a = Tensor::cat(discrete, 0);
        ro.actions = to_ints(a.clone())?.into_iter().map(|a| a as u32).collect();
        // The sampled actions are i32, as the simulator reads them.
        let classes = Tensor::<1, Int>::arange(0..ro.action_dim as i64, device).cast(IntDType::I32);
        let rows = ro.steps * ro.agents;
        Ok(a.repeat_dim(1, ro.action_dim).equal(classes.unsqueeze_dim::<2>(0).repeat_dim(0, rows)).float())
    }
}

/// The simulator has run the rollout's actions already; one that is not valid means the
/// sampling is broken, and the run stops rather than learn from it.
fn check_actions(env: &GpuVecEnv, ro: &Rollout) -> anyhow::Result<()> {
    let (f, n, ad) = (env.factories(), ro.agents, ro.action_dim);
    for t in 0..ro.steps {
        let a = if ro.continuous {
            Actions::Continuous(&ro.actions_continuous[t * n * ad..(t + 1) * n * ad])
        } else {
            Actions::Discrete(&ro.actions[t * n..(t + 1) * n])
        };
        validate_actions(env.scenario(), f, a).with_context(|| format!("step {t} of a rollout sampled on the GPU"))?;
    }
    Ok(())
}

/// The memories at the sequence starts in [`DeviceRollout::seq_memory`]'s layout: per
/// part, the chunks' memories one after another (row chunk · n + a); `None` without memory.
fn seq_memory_rows(seq_mem: Vec<Memory>) -> Option<Memory> {
    (!seq_mem.is_empty()).then(|| {
        let mut parts: [Vec<Tensor<2>>; 4] = Default::default();
        for m in seq_mem {
            for (part, x) in parts.iter_mut().zip(m) {
                part.push(x);
            }
        }
        parts.map(|p| Tensor::cat(p, 0))
    })
}

/// Books each step's rewards and episode ends (the `done` word of the factories' clocks),
/// read back from the device, into the rollout and the collector, as the host's rollout
/// does ([`Ppo::record_step`]).
fn book_steps(
    ppo: &Ppo,
    ro: &mut Rollout,
    col: &mut Collector,
    rewards: Tensor<1>,
    clocks: Tensor<2, Int>,
    lifters: usize,
) -> anyhow::Result<()> {
    let rewards = to_vec(rewards)?;
    let clocks = to_ints(clocks)?;
    let (n, f) = (ro.agents, ro.agents / lifters);
    let mut ended = vec![false; n];
    for t in 0..ro.steps {
        let dones: Vec<u32> = (0..f).map(|k| clocks[(t * f + k) * CLOCK_WORDS + DONE_WORD] as u32).collect();
        ppo.record_step(ro, col, t, lifters, &rewards[t * n..(t + 1) * n], &dones, &mut ended);
    }
    Ok(())
}
