//! [`GpuVecEnv`]: the factories stepped by the WGSL kernels, with the semantics of
//! [`crate::sim::vecenv::CpuVecEnv`].
//!
//! Buffers, bind groups and pipelines are created once. A step uploads the actions and
//! records every kernel, some fused into one dispatch ([`plan_passes`]), into one
//! compute pass, with no readback; results come back only when a trait method asks for
//! them, into a host mirror of the [`World`] that tracks which of its fields are current.
//! Per-factory buffers are split into chunks of factories so that none exceeds the
//! adapter's largest storage binding (observations for 65 536 × 6 lifters are 247 MB;
//! lavapipe binds at most 128 MiB).

use super::buffers::{Buf, UNIFORM_SCENE_BYTES};
use super::context::{GpuContext, Pipeline};
use super::kernels::{ArraySizes, KERNELS, Kernel, WORKGROUP, plan_passes};
use super::options::{GpuLayout, GpuOptions, ObsStores};
use crate::sim::layout::{ChunkInfo, FactoryStats, StepEvents};
use crate::sim::rules::{self, Phase};
use crate::sim::scenario::{Scenario, SceneArray};
use crate::sim::state::{Dims, Field, World};
use crate::sim::vecenv::{
    Actions, VecEnv, available_memory, encode_actions, ensure_memory_for, fresh_world, restart_scenario,
    validate_actions,
};
use anyhow::Context as _;
use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt as _;

struct Chunk {
    first: usize,
    factories: usize,
    /// Bound by every pass's bind group.
    info: wgpu::Buffer,
    state: BTreeMap<Field, wgpu::Buffer>,
    /// Readback buffers, made on first use.
    staging: BTreeMap<Field, wgpu::Buffer>,
    /// One per pass of [`GpuVecEnv::passes`], in its order.
    groups: Vec<wgpu::BindGroup>,
}

pub struct GpuVecEnv {
    ctx: Arc<GpuContext>,
    scenario: Scenario,
    dims: Dims,
    chunks: Vec<Chunk>,
    /// Every pass compiled so far, in the order first asked for.
    passes: Vec<Arc<Pipeline>>,
    sizes: ArraySizes,
    /// The most storage buffers a fused pass of a decision or a reset may bind: 0, so
    /// nothing fuses, with [`GpuLayout::unfused`].
    max_fused_storage: u32,
    /// The passes of a decision and of a reset, as indices into `passes`, made once.
    step_order: Arc<[usize]>,
    reset_order: Arc<[usize]>,
    max_groups: u32,
    params: wgpu::Buffer,
    scene: BTreeMap<SceneArray, wgpu::Buffer>,
    mirror: World,
    /// Per field: whether the mirror holds what the GPU holds.
    fresh: Vec<bool>,
}

/// The kernels of one decision: the dynamics `decision_period` times, then the
/// observations (as `rules::step_factory`).
fn step_kernels(s: &Scenario) -> Vec<&'static str> {
    let dynamics: Vec<&str> = rules::phase(Phase::Dynamics).map(|r| r.name).collect();
    let mut names = dynamics.repeat(s.params.decision_period as usize);
    names.extend(rules::phase(Phase::Observation).map(|r| r.name));
    names
}

/// The kernels of [`VecEnv::reset`]: every factory restarts, then the observations.
fn reset_kernels() -> Vec<&'static str> {
    std::iter::once("reset_factories").chain(rules::phase(Phase::Observation).map(|r| r.name)).collect()
}

/// Lifters a workgroup of staged observations holds ([`ArraySizes::staged_obs_rows`]):
/// as many rows of `obs_len` floats as `workgroup_bytes` of workgroup memory hold, at
/// most [`WORKGROUP`](super::kernels::WORKGROUP), in whole warps of 32 where there is
/// room for one.
fn staged_obs_rows(obs_len: u32, workgroup_bytes: u32) -> anyhow::Result<u32> {
    let row = obs_len * 4;
    let fit = workgroup_bytes / row;
    anyhow::ensure!(
        fit >= 1,
        "staging the observation stores needs {row} bytes of workgroup memory for one lifter's observation, \
         more than this device has ({workgroup_bytes})"
    );
    let rows = fit.min(WORKGROUP);
    Ok(if rows >= 32 { rows / 32 * 32 } else { rows })
}

/// `groups` workgroups as an (x, y) grid with x ≤ `max`: as few rows as fit, each as
/// short as covers them, so that at most `y - 1` workgroups (the shaders' bounds check
/// returns them at once) lie beyond the last thread; folding into full rows of `max`
/// launched up to `max - 1` idle ones (about 57 k at 65 536 factories × 6 lifters).
fn fold_groups(groups: u64, max: u64) -> (u64, u64) {
    let y = groups.div_ceil(max);
    (groups.div_ceil(y), y)
}

/// Maps `slices` for reading and waits for the GPU; the first mapping error fails, as
/// "`what`: error".
fn map_and_wait(ctx: &GpuContext, slices: &[wgpu::BufferSlice<'_>], what: &str) -> anyhow::Result<()> {
    let failed = Arc::new(Mutex::new(None::<String>));
    for slice in slices {
        let f = failed.clone();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            if let Err(e) = r {
                *f.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
            }
        });
    }
    ctx.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
    if let Some(e) = failed.lock().unwrap_or_else(|p| p.into_inner()).take() {
        anyhow::bail!("{what}: {e}");
    }
    Ok(())
}

/// The kernels named `names`.
fn kernels_named(names: &[&str]) -> anyhow::Result<Vec<&'static Kernel>> {
    names.iter().map(|name| super::kernels::kernel(name).with_context(|| format!("no kernel named `{name}`"))).collect()
}

/// GPU time per pass from timestamp queries written around one compute pass per
/// dispatch ([`GpuVecEnv::step_resident`]). Needs `Features::TIMESTAMP_QUERY`; what a
/// pass of its own costs (a barrier, on most drivers one the single pass has anyway) is
/// inside the times, so their sum is a little above an unprofiled step.
pub struct KernelProfiler {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// The pass ([`Pass::name`](super::kernels::Pass::name)) of each recorded compute
    /// pass, in order; pass `i` wrote queries `2i` and `2i + 1`.
    passes: Vec<String>,
    capacity: u32,
    nanoseconds_per_tick: f64,
}

impl KernelProfiler {
    /// Room for `passes` timed passes (at most half of wgpu's 4096 queries per set).
    pub fn new(ctx: &GpuContext, passes: u32) -> anyhow::Result<Self> {
        anyhow::ensure!(
            ctx.device.features().contains(wgpu::Features::TIMESTAMP_QUERY),
            "{} has no timestamp queries (TIMESTAMP_QUERY), so the per-kernel split cannot be measured",
            ctx.describe()
        );
        let capacity = passes.clamp(1, wgpu::QUERY_SET_MAX_QUERIES / 2);
        let bytes = 2 * capacity as u64 * wgpu::QUERY_SIZE as u64;
        let buffer = |label, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        Ok(KernelProfiler {
            queries: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("kernel times"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * capacity,
            }),
            resolved: buffer("kernel times", wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC),
            readback: buffer("kernel times readback", wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
            passes: vec![],
            capacity,
            nanoseconds_per_tick: ctx.queue.get_timestamp_period() as f64,
        })
    }

    /// The query indices of the next pass, which runs `name`.
    fn next(&mut self, name: &str) -> anyhow::Result<(u32, u32)> {
        let i = self.passes.len() as u32;
        anyhow::ensure!(
            i < self.capacity,
            "the kernel profiler holds {} passes; profile fewer decisions at once",
            self.capacity
        );
        self.passes.push(name.to_string());
        Ok((2 * i, 2 * i + 1))
    }

    fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        let n = 2 * self.passes.len() as u32;
        if n > 0 {
            enc.resolve_query_set(&self.queries, 0..n, &self.resolved, 0);
            enc.copy_buffer_to_buffer(&self.resolved, 0, &self.readback, 0, n as u64 * wgpu::QUERY_SIZE as u64);
        }
    }

    /// Waits for the GPU and returns the seconds each pass (a kernel, or fused kernels
    /// named `a+b`) took over the passes recorded since the last call, summed per pass,
    /// in the order they first ran.
    pub fn read(&mut self, ctx: &GpuContext) -> anyhow::Result<Vec<(String, f64)>> {
        let n = self.passes.len();
        if n == 0 {
            return Ok(vec![]);
        }
        let bytes = n as u64 * 2 * wgpu::QUERY_SIZE as u64;
        let slice = self.readback.slice(..bytes);
        map_and_wait(ctx, &[slice], "reading the kernel timestamps back")?;
        let ticks: Vec<u64> =
            bytemuck::cast_slice(&slice.get_mapped_range().context("reading the kernel timestamps")?).to_vec();
        self.readback.unmap();
        let mut times: Vec<(String, f64)> = vec![];
        for (name, pair) in self.passes.drain(..).zip(ticks.chunks_exact(2)) {
            let seconds = pair[1].saturating_sub(pair[0]) as f64 * self.nanoseconds_per_tick * 1e-9;
            match times.iter_mut().find(|(k, _)| *k == name) {
                Some((_, t)) => *t += seconds,
                None => times.push((name, seconds)),
            }
        }
        ctx.take_error()?;
        Ok(times)
    }
}

/// The most factories one chunk may hold on this device.
fn chunk_capacity(ctx: &GpuContext, d: &Dims, opts: GpuOptions) -> anyhow::Result<usize> {
    let limit = ctx.largest_binding();
    let mut cap = opts.max_chunk_factories.unwrap_or(usize::MAX).max(1);
    for &f in Field::ALL {
        let per = f.bytes_per_factory(d) as u64;
        anyhow::ensure!(
            per <= limit,
            "one factory's `{}` needs {per} bytes, more than the largest storage binding of {} ({limit} bytes)",
            f.name(),
            ctx.describe()
        );
        cap = cap.min((limit / per) as usize);
    }
    Ok(cap)
}

/// Every kernel binds no more storage buffers, nor uniform buffers, than the device allows.
fn check_binding_counts(ctx: &GpuContext, sizes: &ArraySizes) -> anyhow::Result<()> {
    let limits = ctx.limits();
    for k in KERNELS {
        let bindings = k.all_bindings();
        let uniform = bindings.iter().filter(|(b, _)| b.is_uniform(sizes.uniform_scene)).count() as u32;
        let storage = bindings.len() as u32 - uniform;
        for (count, kind, allowed) in [
            (storage, "storage", limits.max_storage_buffers_per_shader_stage),
            (uniform, "uniform", limits.max_uniform_buffers_per_shader_stage),
        ] {
            anyhow::ensure!(
                count <= allowed,
                "kernel {} binds {count} {kind} buffers; {} allows {allowed}",
                k.name,
                ctx.describe()
            );
        }
    }
    Ok(())
}

/// [`ArraySizes::uniform_scene`] on a device with `limits`: every scenario array that
/// fits [`UNIFORM_SCENE_BYTES`], in [`SceneArray::ALL`]'s order while a stage has room
/// for one more uniform buffer beside `params` and `chunk` (every array, on lavapipe and
/// on most GPUs).
fn uniform_scene(s: &Scenario, limits: &wgpu::Limits) -> u32 {
    if limits.max_uniform_buffer_binding_size < UNIFORM_SCENE_BYTES {
        return 0;
    }
    let room = limits.max_uniform_buffers_per_shader_stage.saturating_sub(2);
    SceneArray::ALL
        .iter()
        .filter(|&&a| s.array_bytes(a).len() as u64 <= UNIFORM_SCENE_BYTES)
        .take(room as usize)
        .fold(0, |bits, &a| bits | 1 << a as u32)
}

/// The scenario's arrays, read-only. A binding cannot be empty: a scenario without
/// machines still gets one (never read) element. One bound as a uniform buffer is
/// [`UNIFORM_SCENE_BYTES`] long, as its WGSL array.
fn scene_buffers(device: &wgpu::Device, s: &Scenario, sizes: &ArraySizes) -> BTreeMap<SceneArray, wgpu::Buffer> {
    SceneArray::ALL
        .iter()
        .map(|&a| {
            let mut contents = s.array_bytes(a).to_vec();
            let len = if sizes.uniform_scene(a) { UNIFORM_SCENE_BYTES as usize } else { a.element_bytes() };
            if contents.len() < len {
                contents.resize(len, 0);
            }
            let buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(a.name()),
                contents: &contents,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            });
            (a, buf)
        })
        .collect()
}

/// The sizes and layouts the kernels of `scenario` are compiled with on `ctx`'s device,
/// as `layout` asks.
fn compiled_sizes(ctx: &GpuContext, scenario: &Scenario, layout: GpuLayout) -> anyhow::Result<ArraySizes> {
    let of_scenario = ArraySizes::of(scenario);
    let staged_obs_rows = if layout.obs_stores == ObsStores::Staged {
        staged_obs_rows(of_scenario.obs_len(), ctx.limits().max_compute_workgroup_storage_size)?
    } else {
        0
    };
    Ok(ArraySizes {
        constant_counts: layout.constant_counts,
        ray_threads: layout.ray_threads,
        obs_stores: layout.obs_stores,
        staged_obs_rows,
        subgroup_loads: !layout.plain_loads && ctx.device.features().contains(wgpu::Features::SUBGROUP),
        uniform_scene: if layout.scene_in_storage { 0 } else { uniform_scene(scenario, &ctx.limits()) },
        ..of_scenario
    })
}

/// The `params` buffer, the scenario's arrays and the factories in as few chunks of at most
/// `cap` as hold them, of equal sizes but the last.
fn allocate(
    ctx: &GpuContext,
    scenario: &Scenario,
    dims: &Dims,
    sizes: &ArraySizes,
    cap: usize,
) -> anyhow::Result<(wgpu::Buffer, BTreeMap<SceneArray, wgpu::Buffer>, Vec<Chunk>)> {
    let count = dims.factories.div_ceil(cap);
    let size = dims.factories.div_ceil(count);
    let device = &ctx.device;
    ctx.checked(&format!("allocating {} factories on {}", dims.factories, ctx.describe()), || {
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&scenario.params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let scene = scene_buffers(device, scenario, sizes);
        let chunks: Vec<Chunk> =
            (0..count).map(|c| make_chunk(device, dims, c * size, size.min(dims.factories - c * size))).collect();
        (params, scene, chunks)
    })
}

/// Factories `first..first + factories`, with their state buffers; their bind groups
/// are made with each pass ([`GpuVecEnv::passes_for`]).
fn make_chunk(device: &wgpu::Device, dims: &Dims, first: usize, factories: usize) -> Chunk {
    let info = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("chunk"),
        contents: bytemuck::bytes_of(&ChunkInfo {
            first_factory: first as u32,
            factories: factories as u32,
            ..Default::default()
        }),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let state: BTreeMap<Field, wgpu::Buffer> = Field::ALL
        .iter()
        .map(|&f| {
            let buf = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(f.name()),
                size: (f.bytes_per_factory(dims) * factories) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (f, buf)
        })
        .collect();
    Chunk { first, factories, info, state, staging: BTreeMap::new(), groups: vec![] }
}

impl GpuVecEnv {
    /// F factories at the start of episode 0, on a shared device.
    pub fn with_context(
        ctx: Arc<GpuContext>,
        scenario: &Scenario,
        factories: usize,
        opts: GpuOptions,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(factories >= 1, "need at least one factory");
        // The host's mirror, and on a software adapter the device's state in host memory.
        let copies = if ctx.info.device_type == wgpu::DeviceType::Cpu { 2 } else { 1 };
        ensure_memory_for(&Dims::new(scenario, factories), copies, available_memory())?;
        let mut s = scenario.clone();
        s.params.factories = factories as u32;
        let world = World::new(&s, factories);
        let mut env = Self::build(ctx, s, world, opts)?;
        env.reset()?;
        Ok(env)
    }

    /// Starts from a given state, as [`crate::sim::vecenv::CpuVecEnv::from_world`] (kernel
    /// tests, tools), refused where the rules could not have made it
    /// ([`World::check_consistent`]). Nothing runs until asked.
    pub fn from_world(
        ctx: Arc<GpuContext>,
        scenario: &Scenario,
        world: World,
        opts: GpuOptions,
    ) -> anyhow::Result<Self> {
        let mut s = scenario.clone();
        s.params.factories = world.dims.factories as u32;
        world.check_consistent(&s)?;
        anyhow::ensure!(
            world.first_factory == 0,
            "a GPU environment starts from a whole world, not one cut from another"
        );
        Self::build(ctx, s, world, opts)
    }

    fn build(ctx: Arc<GpuContext>, scenario: Scenario, world: World, opts: GpuOptions) -> anyhow::Result<Self> {
        let dims = world.dims;
        anyhow::ensure!(dims.factories >= 1, "need at least one factory");
        let sizes = compiled_sizes(&ctx, &scenario, opts.layout)?;
        check_binding_counts(&ctx, &sizes)?;
        let cap = chunk_capacity(&ctx, &dims, opts)?;
        let (params, scene, chunks) = allocate(&ctx, &scenario, &dims, &sizes, cap)?;
        let limits = ctx.limits();
        let mut env = GpuVecEnv {
            max_groups: opts
                .max_workgroups_per_dimension
                .unwrap_or(u32::MAX)
                .clamp(1, limits.max_compute_workgroups_per_dimension),
            ctx,
            scenario,
            dims,
            chunks,
            passes: vec![],
            sizes,
            max_fused_storage: if opts.layout.unfused {
                0
            } else {
                opts.max_fused_storage_buffers.unwrap_or(u32::MAX).min(limits.max_storage_buffers_per_shader_stage)
            },
            step_order: Arc::new([]),
            reset_order: Arc::new([]),
            params,
            scene,
            mirror: world,
            fresh: vec![true; Field::ALL.len()],
        };
        env.step_order = env.passes_for(&step_kernels(&env.scenario), env.max_fused_storage)?.into();
        env.reset_order = env.passes_for(&reset_kernels(), env.max_fused_storage)?.into();
        env.check_one_obs_writer(opts.layout.obs_stores)?;
        env.upload(Field::ALL);
        Ok(env)
    }

    /// Skipped or staged observation stores need one pass of a decision, and one of a
    /// reset, to write all the observations.
    fn check_one_obs_writer(&self, obs_stores: ObsStores) -> anyhow::Result<()> {
        let doing = match obs_stores {
            ObsStores::Scattered => return Ok(()),
            ObsStores::Skipped => "skipping",
            ObsStores::Staged => "staging",
        };
        // Each pass that writes observations stores its own sum at the thread's index,
        // or its staged rows whole, so a second such pass would overwrite the first one's.
        for order in [&self.step_order, &self.reset_order] {
            let writers: Vec<&str> = order
                .iter()
                .map(|&k| &self.passes[k])
                .filter(|p| p.pass.written().any(|f| f == Field::Obs))
                .map(|p| p.name.as_str())
                .collect();
            anyhow::ensure!(
                writers.len() == 1,
                "{doing} the observation stores needs one pass to write all the observations, but {} do ({}): \
                 turn off the unfused or the ray-threads layout, or this device's storage-buffer limit splits them",
                writers.len(),
                writers.join(", ")
            );
        }
        Ok(())
    }

    /// The kernels `names` in passes, fused as [`plan_passes`] allows with at most
    /// `max_storage` storage buffers a fused pass (0: none fused), as indices into
    /// `passes`; a pass not compiled before is compiled and bound to every chunk here.
    fn passes_for(&mut self, names: &[&str], max_storage: u32) -> anyhow::Result<Vec<usize>> {
        let mut order = vec![];
        for pass in plan_passes(&kernels_named(names)?, &self.sizes, max_storage) {
            let name = pass.name();
            if let Some(at) = self.passes.iter().position(|p| p.name == name) {
                order.push(at);
                continue;
            }
            let p = self.ctx.pipeline(&pass, self.sizes)?;
            let groups = self.ctx.checked(&format!("binding kernel {name}"), || {
                self.chunks.iter().map(|c| self.bind_group(&p, c)).collect::<Vec<_>>()
            })?;
            for (c, g) in self.chunks.iter_mut().zip(groups) {
                c.groups.push(g);
            }
            order.push(self.passes.len());
            self.passes.push(p);
        }
        Ok(order)
    }

    /// Chunk `c`'s bind group of pass `p`.
    fn bind_group(&self, p: &Pipeline, c: &Chunk) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = p
            .pass
            .all_bindings()
            .iter()
            .map(|&(b, _)| wgpu::BindGroupEntry {
                binding: b.binding(),
                resource: match b {
                    Buf::Params => self.params.as_entire_binding(),
                    Buf::Chunk => c.info.as_entire_binding(),
                    Buf::Scene(a) => self.scene[&a].as_entire_binding(),
                    Buf::State(f) => c.state[&f].as_entire_binding(),
                },
            })
            .collect();
        self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&p.name),
            layout: &p.layout,
            entries: &entries,
        })
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// The sizes and layouts the kernels are compiled with.
    pub fn array_sizes(&self) -> ArraySizes {
        self.sizes
    }

    /// How the factories are split into chunks (their factory ranges).
    pub fn chunks(&self) -> Vec<Range<usize>> {
        self.chunks.iter().map(|c| c.first..c.first + c.factories).collect()
    }

    /// Bytes of the state field `f` over all factories (the size of its `World` field).
    pub fn buffer_bytes(&self, f: Field) -> u64 {
        (f.bytes_per_factory(&self.dims) * self.dims.factories) as u64
    }

    /// Records copies of the state field `f` of every chunk into `dst` from byte
    /// `offset`, in factory order: the layout of the `World` field, so a trainer gets
    /// the observations, rewards or clocks of all factories in one contiguous range.
    /// What lands there is what the GPU holds once the queue has run the copies.
    pub fn encode_copy_out(&self, enc: &mut wgpu::CommandEncoder, f: Field, dst: &wgpu::Buffer, offset: u64) {
        let per = f.bytes_per_factory(&self.dims) as u64;
        for c in &self.chunks {
            enc.copy_buffer_to_buffer(&c.state[&f], 0, dst, offset + per * c.first as u64, per * c.factories as u64);
        }
    }

    /// Steps every factory with actions that are already on the device: `actions` holds,
    /// from byte `offset`, the action words of every lifter as [`encode_actions`] lays
    /// them out (discrete indices as u32, continuous values as f32 bits). They are copied
    /// into the chunks' action buffers and the step kernels run after the copies, in
    /// one submission. Unlike [`VecEnv::step`] nothing checks them here: the caller
    /// guarantees they are valid (see `learn::algo::ppo::gpu_collect`).
    pub fn step_with_device_actions(&mut self, actions: &wgpu::Buffer, offset: u64) -> anyhow::Result<()> {
        self.step_resident(actions, &[offset], None)
    }

    /// One decision per entry of `offsets`, all in one submission: decision `d` copies
    /// the action words at `offsets[d]` of `actions` (laid out as for
    /// [`Self::step_with_device_actions`]) and runs the step kernels. Nothing is read
    /// back or waited for, so the host only records commands (the resident bench). With
    /// `profile`, every dispatch gets a compute pass of its own with timestamps around
    /// it, which [`KernelProfiler::read`] turns into GPU time per pass.
    pub fn step_resident(
        &mut self,
        actions: &wgpu::Buffer,
        offsets: &[u64],
        mut profile: Option<&mut KernelProfiler>,
    ) -> anyhow::Result<()> {
        let order = self.step_order.clone();
        let per = Field::Actions.bytes_per_factory(&self.dims) as u64;
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("step") });
        for &offset in offsets {
            for c in &self.chunks {
                enc.copy_buffer_to_buffer(
                    actions,
                    offset + per * c.first as u64,
                    &c.state[&Field::Actions],
                    0,
                    per * c.factories as u64,
                );
            }
            self.record(&mut enc, &order, profile.as_deref_mut())?;
        }
        if let Some(p) = profile {
            p.resolve(&mut enc);
        }
        self.submit(enc, &order)?;
        // The mirror's actions are not the ones the GPU now holds.
        self.fresh[Field::Actions as usize] = false;
        Ok(())
    }

    /// Passes (over all chunks, one dispatch each) in one decision.
    pub fn passes_per_decision(&self) -> usize {
        self.step_order.len()
    }

    /// Blocks until the GPU has finished everything submitted so far.
    pub fn wait(&self) -> anyhow::Result<()> {
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
        self.ctx.take_error()
    }

    /// Runs the named kernels in order over every factory (kernel tests): each alone, or
    /// `fused` as a decision fuses them. Returns the names of the passes run.
    pub fn run_kernels(&mut self, names: &[&str], fused: bool) -> anyhow::Result<Vec<String>> {
        let order = self.passes_for(names, if fused { self.max_fused_storage } else { 0 })?;
        self.dispatch(&order)?;
        Ok(order.iter().map(|&k| self.passes[k].name.clone()).collect())
    }

    /// The names of a decision's passes, in order (fused kernels joined by `+`).
    pub fn pass_names(&self) -> Vec<String> {
        self.step_order.iter().map(|&k| self.passes[k].name.clone()).collect()
    }

    fn byte_range(&self, c: &Chunk, f: Field) -> Range<usize> {
        let per = f.bytes_per_factory(&self.dims);
        c.first * per..(c.first + c.factories) * per
    }

    /// Copies mirror fields to the GPU.
    fn upload(&mut self, fields: &[Field]) {
        for c in &self.chunks {
            for &f in fields {
                self.ctx.queue.write_buffer(&c.state[&f], 0, &self.mirror.bytes(f)[self.byte_range(c, f)]);
            }
        }
    }

    /// Records and submits the passes `order` (indices into `passes`) in one compute pass.
    fn dispatch(&mut self, order: &[usize]) -> anyhow::Result<()> {
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("step") });
        self.record(&mut enc, order, None)?;
        self.submit(enc, order)
    }

    /// Records the passes `order` (indices into `passes`) over every chunk: in one
    /// compute pass, where wgpu makes each dispatch see the writes of the ones before it,
    /// or with `profile` in one timed compute pass per dispatch.
    fn record(
        &self,
        enc: &mut wgpu::CommandEncoder,
        order: &[usize],
        profile: Option<&mut KernelProfiler>,
    ) -> anyhow::Result<()> {
        let dispatch = |pass: &mut wgpu::ComputePass<'_>, k: usize| {
            let p = &self.passes[k];
            let per = p.pass.threads().per_factory(&self.scenario);
            for c in &self.chunks {
                let groups = p.grid.workgroups(per, c.factories);
                if groups == 0 {
                    continue;
                }
                let (x, y) = fold_groups(groups, self.max_groups as u64);
                pass.set_pipeline(&p.pipeline);
                pass.set_bind_group(0, &c.groups[k], &[]);
                pass.dispatch_workgroups(x as u32, y as u32, 1);
            }
        };
        match profile {
            None => {
                let mut pass = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("step"), timestamp_writes: None });
                for &k in order {
                    dispatch(&mut pass, k);
                }
            }
            Some(prof) => {
                for &k in order {
                    let name = &self.passes[k].name;
                    let (begin, end) = prof.next(name)?;
                    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(name),
                        timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                            query_set: &prof.queries,
                            beginning_of_pass_write_index: Some(begin),
                            end_of_pass_write_index: Some(end),
                        }),
                    });
                    dispatch(&mut pass, k);
                }
            }
        }
        Ok(())
    }

    /// Submits `enc`, whose compute passes ran the kernels `order`: the fields they
    /// write are no longer current in the mirror.
    fn submit(&mut self, enc: wgpu::CommandEncoder, order: &[usize]) -> anyhow::Result<()> {
        self.ctx.queue.submit([enc.finish()]);
        for &k in order {
            for f in self.passes[k].pass.written() {
                self.fresh[f as usize] = false;
            }
        }
        self.ctx.take_error()
    }

    /// Brings the mirror's copies of `bufs` up to date.
    fn download(&mut self, fields: &[Field]) -> anyhow::Result<()> {
        let need: Vec<Field> = fields.iter().copied().filter(|&f| !self.fresh[f as usize]).collect();
        if need.is_empty() {
            return Ok(());
        }
        let device = &self.ctx.device;
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        let dims = self.dims;
        self.ctx.checked("allocating readback buffers", || {
            for c in &mut self.chunks {
                for &b in &need {
                    let size = (b.bytes_per_factory(&dims) * c.factories) as u64;
                    let staging = c.staging.entry(b).or_insert_with(|| {
                        device.create_buffer(&wgpu::BufferDescriptor {
                            label: Some(b.name()),
                            size,
                            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                            mapped_at_creation: false,
                        })
                    });
                    enc.copy_buffer_to_buffer(&c.state[&b], 0, staging, 0, size);
                }
            }
        })?;
        self.ctx.queue.submit([enc.finish()]);
        let slices: Vec<_> = self.chunks.iter().flat_map(|c| need.iter().map(|b| c.staging[b].slice(..))).collect();
        map_and_wait(&self.ctx, &slices, "reading results back from the GPU")?;
        for ci in 0..self.chunks.len() {
            for &b in &need {
                let range = self.byte_range(&self.chunks[ci], b);
                let staging = &self.chunks[ci].staging[&b];
                {
                    let view = staging.slice(..).get_mapped_range().context("reading results back from the GPU")?;
                    let dst = self.mirror.bytes_mut(b);
                    dst[range].copy_from_slice(&view);
                }
                staging.unmap();
            }
        }
        for &b in &need {
            self.fresh[b as usize] = true;
        }
        self.ctx.take_error()
    }
}

impl VecEnv for GpuVecEnv {
    fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    fn factories(&self) -> usize {
        self.dims.factories
    }
    fn reset(&mut self) -> anyhow::Result<()> {
        self.mirror.copy_from(&fresh_world(&self.scenario, self.dims.factories));
        self.upload(Field::ALL);
        self.fresh.iter_mut().for_each(|f| *f = true);
        self.dispatch(&self.reset_order.clone())
    }
    fn restart(&mut self, scenario: &Scenario) -> anyhow::Result<()> {
        let s = restart_scenario(&self.scenario, scenario, self.dims.factories)?;
        // The pipelines are specialised to the array sizes and the buffers sized to the
        // layout, so only contents may change: the seed, and a layout of equal counts.
        anyhow::ensure!(
            ArraySizes::of(&s) == ArraySizes::of(&self.scenario)
                && SceneArray::ALL.iter().all(|&a| s.array_bytes(a).len() == self.scenario.array_bytes(a).len()),
            "the GPU path restarts only a layout of the same sizes; `{}` differs: make a new environment",
            s.config.name
        );
        let queue = &self.ctx.queue;
        queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&s.params));
        for &a in SceneArray::ALL {
            if !s.array_bytes(a).is_empty() {
                queue.write_buffer(&self.scene[&a], 0, s.array_bytes(a));
            }
        }
        self.step_order = self.passes_for(&step_kernels(&s), self.max_fused_storage)?.into();
        self.scenario = s;
        self.reset()
    }
    fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<()> {
        validate_actions(&self.scenario, self.dims.factories, actions)?;
        encode_actions(actions, &mut self.mirror.actions);
        self.upload(&[Field::Actions]);
        self.dispatch(&self.step_order.clone())
    }
    fn observations(&mut self) -> anyhow::Result<&[f32]> {
        self.download(&[Field::Obs])?;
        Ok(&self.mirror.obs)
    }
    fn rewards(&mut self) -> anyhow::Result<&[f32]> {
        self.download(&[Field::DecisionReward])?;
        Ok(&self.mirror.decision_reward)
    }
    fn dones(&mut self) -> anyhow::Result<Vec<u32>> {
        self.download(&[Field::Clock])?;
        Ok(self.mirror.clock.iter().map(|c| c.done).collect())
    }
    fn events(&mut self) -> anyhow::Result<&[StepEvents]> {
        self.download(&[Field::Events])?;
        Ok(&self.mirror.events)
    }
    fn world(&mut self) -> anyhow::Result<&World> {
        self.download(Field::ALL)?;
        Ok(&self.mirror)
    }
    fn stats(&mut self) -> anyhow::Result<&[FactoryStats]> {
        self.download(&[Field::Stats])?;
        Ok(&self.mirror.stats)
    }
    fn fields(&mut self, fields: &[Field]) -> anyhow::Result<&World> {
        self.download(fields)?;
        Ok(&self.mirror)
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::kernels::Pass;

    /// paper-6's decision is its eleven dynamics kernels five times and the five
    /// observation kernels: 60 kernels in 43 passes; a reset is 4 passes.
    #[test]
    fn a_decision_of_paper_6_is_43_dispatches() {
        let s = crate::sim::scenario::load("paper-6", 0).unwrap();
        let sizes = ArraySizes::of(&s);
        let plan = |names: &[&str]| plan_passes(&kernels_named(names).unwrap(), &sizes, u32::MAX);
        assert_eq!((s.params.decision_period, step_kernels(&s).len()), (5, 60));
        let step = plan(&step_kernels(&s));
        assert_eq!(step.len(), 43);
        assert_eq!(step.iter().filter(|p| p.name() == "resolve_picks+drop_bricks").count(), 5);
        assert_eq!(step.iter().filter(|p| p.name() == "apply_faults+advance_clock+reset_factories").count(), 5);
        assert_eq!(step.last().map(Pass::name).as_deref(), Some("observe+cast_rays+mask_moves"));
        let reset: Vec<String> = plan(&reset_kernels()).iter().map(Pass::name).collect();
        assert_eq!(reset, ["reset_factories", "assign_owners", "assign_partitions", "observe+cast_rays+mask_moves"]);
    }

    #[test]
    fn staged_observation_rows_fit_the_workgroup_memory_in_whole_warps() {
        // paper-6's 157 floats: lavapipe's 32 KB, an H100's 48 KB, wgpu's default 16 KB.
        assert_eq!(staged_obs_rows(157, 32_768).unwrap(), 32);
        assert_eq!(staged_obs_rows(157, 49_152).unwrap(), 64);
        assert_eq!(staged_obs_rows(157, 16_384).unwrap(), 26);
        assert_eq!(staged_obs_rows(157, 628).unwrap(), 1);
        let e = staged_obs_rows(589, 2000).unwrap_err().to_string();
        assert!(e.contains("needs 2356 bytes of workgroup memory") && e.contains("(2000)"), "{e}");
    }

    #[test]
    fn the_fold_covers_every_group_and_wastes_less_than_a_row() {
        for max in [1u64, 7, 64, 65_535] {
            for groups in [1u64, 2, 63, 64, 65, 1000, 6144, 65_535, 65_536, 98_304, 393_216, 1 << 22] {
                let (x, y) = fold_groups(groups, max);
                assert!(x <= max && x * y >= groups, "{groups} groups, max {max}: {x} × {y}");
                assert!(x * y - groups < y, "{groups} groups, max {max}: {x} × {y} wastes {}", x * y - groups);
                assert_eq!(y, groups.div_ceil(max), "{groups} groups, max {max}: as few rows as fit");
            }
        }
    }
}
