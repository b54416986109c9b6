//! The device-resident step, for benchmarks: actions that live on the device, several
//! decisions per submission, nothing read back. What it times is the kernels and the
//! recording of their commands, not transfers (`lifters bench --backend gpu --resident`,
//! `benches/gpu_step.rs`).

use super::vecenv::{GpuVecEnv, KernelProfiler};
use crate::sim::vecenv::{VecEnv, random_actions};
use wgpu::util::DeviceExt as _;

/// Random discrete actions for every lifter for `sets` decisions (the counter RNG's
/// [`random_actions`] at steps `0..sets`), uploaded once and cycled through.
pub struct ResidentActions {
    pub buffer: wgpu::Buffer,
    sets: u32,
    bytes_per_set: u64,
}

impl ResidentActions {
    pub fn random(env: &mut GpuVecEnv, sets: u32) -> Self {
        let sets = sets.max(1);
        let s = env.scenario().clone();
        let agents = env.factories() * s.lifters();
        let mut words = vec![0u32; agents * sets as usize];
        for (t, set) in words.chunks_exact_mut(agents).enumerate() {
            random_actions(&s, env.factories(), t as u32, set);
        }
        let buffer = env.context().device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("resident actions"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        ResidentActions { buffer, sets, bytes_per_set: (agents * 4) as u64 }
    }

    /// Byte offsets of the action sets for decisions `first..first + n`.
    pub fn offsets(&self, first: u64, n: u32) -> Vec<u64> {
        (0..n as u64).map(|d| ((first + d) % self.sets as u64) * self.bytes_per_set).collect()
    }

    /// Steps `n` decisions from decision `first` in one submission and waits for them.
    pub fn step(&self, env: &mut GpuVecEnv, first: u64, n: u32) -> anyhow::Result<()> {
        env.step_resident(&self.buffer, &self.offsets(first, n), None)?;
        env.wait()
    }
}

/// GPU seconds per decision of each pass (a kernel, or fused kernels named `a+b`;
/// [`GpuLayout::unfused`](super::GpuLayout::unfused) times every kernel alone), averaged
/// over `decisions` profiled decisions, in step order; the passes of the dynamics count
/// every repeat of the decision period.
pub fn kernel_split(
    env: &mut GpuVecEnv,
    actions: &ResidentActions,
    decisions: u32,
) -> anyhow::Result<Vec<(String, f64)>> {
    let decisions = decisions.max(1);
    let passes = env.passes_per_decision() as u32 * decisions;
    let mut profiler = KernelProfiler::new(env.context(), passes)?;
    env.step_resident(&actions.buffer, &actions.offsets(0, decisions), Some(&mut profiler))?;
    let times = profiler.read(env.context())?;
    Ok(times.into_iter().map(|(k, t)| (k, t / decisions as f64)).collect())
}
