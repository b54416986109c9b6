//! [`GpuVecEnv`]: the factories stepped by the WGSL kernels, with the semantics of
//! [`crate::vecenv::CpuVecEnv`].
//!
//! Buffers, bind groups and pipelines are created once. A step uploads the actions and
//! records every kernel into one compute pass, with no readback; results come back only
//! when a trait method asks for them, into a host mirror of the [`World`] that tracks
//! which of its fields are current. Per-factory buffers are split into chunks of
//! factories so that none exceeds the adapter's largest storage binding (observations
//! for 65 536 × 6 lifters are 247 MB; lavapipe binds at most 128 MiB).

use super::context::{GpuContext, Pipeline};
use super::kernels::{self, Access, Buf, KERNELS, RESET, STATE, STEP, WORLD, world_bytes, world_bytes_mut};
use crate::layout::{ChunkInfo, Params, ResetRequest, StepEvents};
use crate::scenario::Scenario;
use crate::vecenv::{Actions, VecEnv, encode_actions, validate_actions};
use crate::world::{Dims, World};
use anyhow::Context as _;
use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt as _;

/// Construction options.
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// At most this many factories per chunk (the adapter's limits decide otherwise);
    /// tests use it to exercise chunking at small sizes.
    pub max_chunk_factories: Option<usize>,
    /// At most this many workgroups per dispatch dimension (the adapter's limit
    /// otherwise); tests use it to exercise two-dimensional dispatches at small sizes.
    pub max_workgroups_per_dimension: Option<u32>,
}

/// One chunk of factories' observations on the GPU: `factories` of them, factory-major,
/// `obs_len` f32 per lifter, starting at byte 0 of `buffer`.
pub struct ObservationChunk<'a> {
    pub factories: Range<usize>,
    pub buffer: &'a wgpu::Buffer,
}

struct Chunk {
    first: usize,
    factories: usize,
    /// Bound by every kernel's bind group; kept here so its lifetime is plain.
    _info: wgpu::Buffer,
    state: BTreeMap<Buf, wgpu::Buffer>,
    /// Readback buffers, made on first use.
    staging: BTreeMap<Buf, wgpu::Buffer>,
    /// One per kernel, in `KERNELS` order.
    groups: Vec<wgpu::BindGroup>,
}

pub struct GpuVecEnv {
    ctx: Arc<GpuContext>,
    scenario: Scenario,
    dims: Dims,
    chunks: Vec<Chunk>,
    /// In `KERNELS` order.
    pipelines: Vec<Arc<Pipeline>>,
    max_groups: u32,
    _params: wgpu::Buffer,
    _scene: BTreeMap<Buf, wgpu::Buffer>,
    mirror: World,
    /// Per `Buf`: whether the mirror holds what the GPU holds.
    fresh: Vec<bool>,
}

fn bytes_per_factory(d: &Dims, b: Buf) -> u64 {
    (b.per_factory(d) * b.element_bytes()) as u64
}

/// The most factories one chunk may hold on this device.
fn chunk_capacity(ctx: &GpuContext, d: &Dims, opts: GpuOptions) -> anyhow::Result<usize> {
    let l = ctx.limits();
    let limit = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
    let mut cap = opts.max_chunk_factories.unwrap_or(usize::MAX).max(1);
    for b in STATE {
        let per = bytes_per_factory(d, b);
        anyhow::ensure!(
            per <= limit,
            "one factory's `{}` needs {per} bytes, more than the largest storage binding of {} ({limit} bytes)",
            b.name(),
            ctx.describe()
        );
        cap = cap.min((limit / per) as usize);
    }
    Ok(cap)
}

impl GpuVecEnv {
    /// F factories at the start of episode 0, on a device of their own.
    pub fn new(scenario: &Scenario, factories: usize) -> anyhow::Result<Self> {
        Self::with_context(GpuContext::new()?, scenario, factories, GpuOptions::default())
    }

    /// F factories at the start of episode 0, on a shared device.
    pub fn with_context(ctx: Arc<GpuContext>, scenario: &Scenario, factories: usize, opts: GpuOptions) -> anyhow::Result<Self> {
        anyhow::ensure!(factories >= 1, "need at least one factory");
        let mut s = scenario.clone();
        s.params.factories = factories as u32;
        let world = World::new(&s, factories);
        let mut env = Self::build(ctx, s, world, opts)?;
        env.reset()?;
        Ok(env)
    }

    /// Starts from a given state, as [`crate::vecenv::CpuVecEnv::from_world`] (kernel
    /// tests, tools). Nothing runs until asked.
    pub fn from_world(ctx: Arc<GpuContext>, scenario: &Scenario, world: World, opts: GpuOptions) -> anyhow::Result<Self> {
        let mut s = scenario.clone();
        s.params.factories = world.dims.factories as u32;
        anyhow::ensure!(world.dims == Dims::new(&s, world.dims.factories), "the world's sizes do not match the scenario");
        Self::build(ctx, s, world, opts)
    }

    fn build(ctx: Arc<GpuContext>, scenario: Scenario, world: World, opts: GpuOptions) -> anyhow::Result<Self> {
        let dims = world.dims;
        anyhow::ensure!(dims.factories >= 1, "need at least one factory");
        for b in WORLD {
            let have = world_bytes(&world, b).map_or(0, |x| x.len()) as u64;
            let want = bytes_per_factory(&dims, b) * dims.factories as u64;
            anyhow::ensure!(have == want, "the world's `{}` holds {have} bytes, not the {want} its sizes call for", b.name());
        }
        let limits = ctx.limits();
        for k in KERNELS {
            let storage = k.all_bindings().iter().filter(|(b, _)| !b.is_uniform()).count() as u32;
            anyhow::ensure!(
                storage <= limits.max_storage_buffers_per_shader_stage,
                "kernel {} binds {storage} storage buffers; {} allows {}",
                k.name,
                ctx.describe(),
                limits.max_storage_buffers_per_shader_stage
            );
        }
        let pipelines = KERNELS.iter().map(|k| ctx.pipeline(k.name)).collect::<anyhow::Result<Vec<_>>>()?;
        let cap = chunk_capacity(&ctx, &dims, opts)?;
        let count = dims.factories.div_ceil(cap);
        let size = dims.factories.div_ceil(count);
        let device = &ctx.device;
        let (params, scene, chunks) = ctx.checked(&format!("allocating {} factories on {}", dims.factories, ctx.describe()), || {
            let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("params"),
                contents: bytemuck::bytes_of(&scenario.params),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            });
            let scene: BTreeMap<Buf, wgpu::Buffer> = kernels::SCENARIO
                .iter()
                .map(|&b| {
                    let s = &scenario;
                    let bytes: Vec<u8> = match b {
                        Buf::Boxes => bytemuck::cast_slice(&s.boxes).to_vec(),
                        Buf::Trucks => bytemuck::cast_slice(&s.trucks).to_vec(),
                        Buf::Machines => bytemuck::cast_slice(&s.machines).to_vec(),
                        Buf::Routes => bytemuck::cast_slice(&s.routes).to_vec(),
                        Buf::Waypoints => bytemuck::cast_slice(&s.waypoints).to_vec(),
                        Buf::Stock => bytemuck::cast_slice(&s.stock).to_vec(),
                        Buf::Spawns => bytemuck::cast_slice(&s.spawns).to_vec(),
                        Buf::Faults => bytemuck::cast_slice(&s.faults).to_vec(),
                        Buf::RayDirs => bytemuck::cast_slice(&s.ray_dirs).to_vec(),
                        _ => unreachable!("not a scenario buffer"),
                    };
                    // A binding cannot be empty: a scenario without machines still gets
                    // one (never read) element.
                    let bytes = if bytes.is_empty() { vec![0u8; b.element_bytes()] } else { bytes };
                    let buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(b.name()),
                        contents: &bytes,
                        usage: wgpu::BufferUsages::STORAGE,
                    });
                    (b, buf)
                })
                .collect();
            let chunks: Vec<Chunk> = (0..count)
                .map(|c| {
                    let first = c * size;
                    let factories = size.min(dims.factories - first);
                    let info = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("chunk"),
                        contents: bytemuck::bytes_of(&ChunkInfo {
                            first_factory: first as u32,
                            factories: factories as u32,
                            ..Default::default()
                        }),
                        usage: wgpu::BufferUsages::UNIFORM,
                    });
                    let state = STATE
                        .iter()
                        .map(|&b| {
                            let buf = device.create_buffer(&wgpu::BufferDescriptor {
                                label: Some(b.name()),
                                size: bytes_per_factory(&dims, b) * factories as u64,
                                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                                mapped_at_creation: false,
                            });
                            (b, buf)
                        })
                        .collect::<BTreeMap<_, _>>();
                    let groups = pipelines
                        .iter()
                        .map(|p| {
                            let entries: Vec<wgpu::BindGroupEntry> = p
                                .kernel
                                .all_bindings()
                                .iter()
                                .map(|&(b, _)| wgpu::BindGroupEntry {
                                    binding: b.binding(),
                                    resource: match b {
                                        Buf::Params => params.as_entire_binding(),
                                        Buf::Chunk => info.as_entire_binding(),
                                        b if scene.contains_key(&b) => scene[&b].as_entire_binding(),
                                        b => state[&b].as_entire_binding(),
                                    },
                                })
                                .collect();
                            device.create_bind_group(&wgpu::BindGroupDescriptor {
                                label: Some(p.kernel.name),
                                layout: &p.layout,
                                entries: &entries,
                            })
                        })
                        .collect();
                    Chunk { first, factories, _info: info, state, staging: BTreeMap::new(), groups }
                })
                .collect();
            (params, scene, chunks)
        })?;
        let mut env = GpuVecEnv {
            max_groups: opts
                .max_workgroups_per_dimension
                .unwrap_or(u32::MAX)
                .clamp(1, limits.max_compute_workgroups_per_dimension),
            ctx,
            scenario,
            dims,
            chunks,
            pipelines,
            _params: params,
            _scene: scene,
            mirror: world,
            fresh: vec![true; Buf::Requests as usize + 1],
        };
        env.upload(&WORLD);
        env.write_requests(ResetRequest::default());
        Ok(env)
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// How the factories are split into chunks (their factory ranges).
    pub fn chunks(&self) -> Vec<Range<usize>> {
        self.chunks.iter().map(|c| c.first..c.first + c.factories).collect()
    }

    /// The observation buffers, one per chunk, for a trainer that reads them on the GPU.
    /// They hold the observations of the last step once the queue has run it.
    pub fn observation_buffers(&self) -> Vec<ObservationChunk<'_>> {
        self.chunks
            .iter()
            .map(|c| ObservationChunk { factories: c.first..c.first + c.factories, buffer: &c.state[&Buf::Obs] })
            .collect()
    }

    /// Bytes of the per-factory buffer `b` over all factories (the size of its `World`
    /// field).
    pub fn buffer_bytes(&self, b: Buf) -> u64 {
        bytes_per_factory(&self.dims, b) * self.dims.factories as u64
    }

    /// Records copies of the per-factory buffer `b` of every chunk into `dst` from byte
    /// `offset`, in factory order: the layout of the `World` field, so a trainer gets
    /// the observations, rewards or clocks of all factories in one contiguous range.
    /// What lands there is what the GPU holds once the queue has run the copies.
    pub fn encode_copy_out(&self, enc: &mut wgpu::CommandEncoder, b: Buf, dst: &wgpu::Buffer, offset: u64) {
        for c in &self.chunks {
            let per = bytes_per_factory(&self.dims, b);
            enc.copy_buffer_to_buffer(&c.state[&b], 0, dst, offset + per * c.first as u64, per * c.factories as u64);
        }
    }

    /// Steps every factory with actions that are already on the device: `actions` holds,
    /// from byte `offset`, the action words of every lifter as [`encode_actions`] lays
    /// them out (discrete indices as u32, continuous values as f32 bits). They are copied
    /// into the chunks' action buffers and the step kernels run after the copies, in
    /// one submission. Unlike [`VecEnv::step`] nothing checks them here: the caller
    /// guarantees they are valid (see `learn::gpu_rollout`).
    pub fn step_with_device_actions(&mut self, actions: &wgpu::Buffer, offset: u64) -> anyhow::Result<()> {
        let per = bytes_per_factory(&self.dims, Buf::Actions);
        let copies: Vec<(usize, u64, u64)> = self.chunks.iter().enumerate().map(|(i, c)| (i, offset + per * c.first as u64, per * c.factories as u64)).collect();
        self.dispatch_after(STEP, |enc, chunks| {
            for (i, src, len) in copies {
                enc.copy_buffer_to_buffer(actions, src, &chunks[i].state[&Buf::Actions], 0, len);
            }
        })?;
        // The mirror's actions are not the ones the GPU now holds.
        self.fresh[Buf::Actions as usize] = false;
        Ok(())
    }

    /// Blocks until the GPU has finished everything submitted so far.
    pub fn wait(&self) -> anyhow::Result<()> {
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
        self.ctx.take_error()
    }

    /// Runs the named kernels alone, in order, over every factory (kernel tests).
    pub fn run_kernels(&mut self, names: &[&str]) -> anyhow::Result<()> {
        self.dispatch(names)
    }

    fn params(&self) -> &Params {
        &self.scenario.params
    }

    fn byte_range(&self, c: &Chunk, b: Buf) -> Range<usize> {
        let per = bytes_per_factory(&self.dims, b) as usize;
        c.first * per..(c.first + c.factories) * per
    }

    /// Copies mirror fields to the GPU.
    fn upload(&mut self, bufs: &[Buf]) {
        for c in &self.chunks {
            for &b in bufs {
                if let Some(bytes) = world_bytes(&self.mirror, b) {
                    self.ctx.queue.write_buffer(&c.state[&b], 0, &bytes[self.byte_range(c, b)]);
                }
            }
        }
    }

    fn write_requests(&self, r: ResetRequest) {
        for c in &self.chunks {
            let all = vec![r; c.factories];
            self.ctx.queue.write_buffer(&c.state[&Buf::Requests], 0, bytemuck::cast_slice(&all));
        }
    }

    /// Records and submits the named kernels, in order, in one compute pass: wgpu makes
    /// each dispatch see the writes of the ones before it.
    fn dispatch(&mut self, names: &[&str]) -> anyhow::Result<()> {
        self.dispatch_after(names, |_, _| {})
    }

    /// [`Self::dispatch`], with `before` recording commands (copies) ahead of the
    /// compute pass in the same command buffer, so the kernels see their results.
    fn dispatch_after(&mut self, names: &[&str], before: impl FnOnce(&mut wgpu::CommandEncoder, &[Chunk])) -> anyhow::Result<()> {
        let mut order = Vec::with_capacity(names.len());
        for name in names {
            order.push(KERNELS.iter().position(|k| k.name == *name).with_context(|| format!("no kernel named `{name}`"))?);
        }
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("step") });
        before(&mut enc, &self.chunks);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("step"), timestamp_writes: None });
            for &k in &order {
                let p = &self.pipelines[k];
                let per = p.kernel.threads.per_factory(self.params()) as u64;
                for c in &self.chunks {
                    let groups = (per * c.factories as u64).div_ceil(kernels::WORKGROUP as u64);
                    if groups == 0 {
                        continue;
                    }
                    let max = self.max_groups as u64;
                    let (x, y) = if groups <= max { (groups, 1) } else { (max, groups.div_ceil(max)) };
                    pass.set_pipeline(&p.pipeline);
                    pass.set_bind_group(0, &c.groups[k], &[]);
                    pass.dispatch_workgroups(x as u32, y as u32, 1);
                }
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        for &k in &order {
            for &(b, access) in self.pipelines[k].kernel.bindings {
                if access != Access::Read {
                    self.fresh[b as usize] = false;
                }
            }
        }
        self.ctx.take_error()
    }

    /// Brings the mirror's copies of `bufs` up to date.
    fn download(&mut self, bufs: &[Buf]) -> anyhow::Result<()> {
        let need: Vec<Buf> = bufs.iter().copied().filter(|&b| !self.fresh[b as usize] && world_bytes(&self.mirror, b).is_some()).collect();
        if need.is_empty() {
            return Ok(());
        }
        let device = &self.ctx.device;
        let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        let dims = self.dims;
        self.ctx.checked("allocating readback buffers", || {
            for c in &mut self.chunks {
                for &b in &need {
                    let size = bytes_per_factory(&dims, b) * c.factories as u64;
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
        let failed = Arc::new(Mutex::new(None::<String>));
        for c in &self.chunks {
            for &b in &need {
                let f = failed.clone();
                c.staging[&b].slice(..).map_async(wgpu::MapMode::Read, move |r| {
                    if let Err(e) = r {
                        *f.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
                    }
                });
            }
        }
        device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
        if let Some(e) = failed.lock().unwrap_or_else(|p| p.into_inner()).take() {
            anyhow::bail!("reading results back from the GPU: {e}");
        }
        for ci in 0..self.chunks.len() {
            for &b in &need {
                let range = self.byte_range(&self.chunks[ci], b);
                let staging = &self.chunks[ci].staging[&b];
                {
                    let view = staging.slice(..).get_mapped_range().context("reading results back from the GPU")?;
                    let dst = world_bytes_mut(&mut self.mirror, b).expect("a world field");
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
        self.mirror = World::new(&self.scenario, self.dims.factories);
        self.upload(&WORLD);
        self.fresh.iter_mut().for_each(|f| *f = true);
        self.write_requests(ResetRequest { reset: 1, spawns: 1, step: 0 });
        self.dispatch(RESET)
    }
    fn step(&mut self, actions: Actions<'_>) -> anyhow::Result<()> {
        validate_actions(&self.scenario, self.dims.factories, actions)?;
        encode_actions(actions, &mut self.mirror.actions);
        self.upload(&[Buf::Actions]);
        self.dispatch(STEP)
    }
    fn observations(&mut self) -> anyhow::Result<&[f32]> {
        self.download(&[Buf::Obs])?;
        Ok(&self.mirror.obs)
    }
    fn rewards(&mut self) -> anyhow::Result<&[f32]> {
        self.download(&[Buf::Reward])?;
        Ok(&self.mirror.reward)
    }
    fn dones(&mut self) -> anyhow::Result<Vec<u32>> {
        self.download(&[Buf::Clock])?;
        Ok(self.mirror.clock.iter().map(|c| c.done).collect())
    }
    fn events(&mut self) -> anyhow::Result<&[StepEvents]> {
        self.download(&[Buf::Events])?;
        Ok(&self.mirror.events)
    }
    fn world(&mut self) -> anyhow::Result<&World> {
        self.download(&WORLD)?;
        Ok(&self.mirror)
    }
    fn as_gpu(&mut self) -> Option<&mut GpuVecEnv> {
        Some(self)
    }
}
