//! Which burn device the networks live on.
//!
//! `--backend cpu` uses one of burn's two pure-Rust CPU backends. Both were measured on
//! this project's network sizes (`lifters bench-nn`, numbers in `docs/learning.md`) and the
//! faster one is [`DEFAULT_CPU`]. `--backend gpu` uses burn's wgpu backend on the
//! simulator's device.

use crate::env::Backend;
use burn::prelude::*;

/// burn's CPU backends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CpuKind {
    /// burn-flex, burn's current pure-Rust CPU backend.
    Flex,
    /// burn-ndarray, deprecated upstream in favour of flex.
    Ndarray,
}

/// The CPU backend `--backend cpu` uses, chosen by measurement (see the module docs).
pub const DEFAULT_CPU: CpuKind = CpuKind::Flex;

pub fn cpu_device(kind: CpuKind) -> Device {
    match kind {
        CpuKind::Flex => Device::flex(),
        #[allow(deprecated)] // measured against flex on purpose
        CpuKind::Ndarray => Device::ndarray(),
    }
}

/// [`GpuContext::device_memory`](crate::gpu::GpuContext::device_memory) of the first device
/// burn adopted: the process opens one adapter (`env::gpu_context`), and burn's runtime does
/// not read the figure in this build.
static ADOPTED_MEMORY: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();

/// burn's device on `ctx`'s wgpu device and queue, with the simulator's handler of
/// uncaptured errors put back over cubecl's, which panics. Once per device: burn registers
/// each setup as a new device.
pub fn adopt(ctx: &crate::gpu::GpuContext) -> Result<Device, String> {
    ADOPTED_MEMORY.get_or_init(|| ctx.device_memory());
    let setup = burn::tensor::wgpu::WgpuSetup {
        instance: ctx.instance.clone(),
        adapter: ctx.adapter.clone(),
        device: ctx.device.clone(),
        queue: ctx.queue.clone(),
        backend: ctx.info.backend,
    };
    let device = Device::wgpu_options()
        .setup(setup)
        .init()
        .map_err(|e| format!("burn cannot adopt the simulator's GPU device: {e:?}"))?;
    ctx.catch_uncaptured_errors();
    Ok(device)
}

/// What burn's allocator can hold on a device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceLimits {
    /// The most bytes one tensor can hold. On wgpu that is cubecl's largest memory page,
    /// one storage binding (`min(max_storage_buffer_binding_size, max_buffer_size)` of the
    /// device, aligned down as its allocator does), past which an allocation fails with a
    /// chain of errors that names neither the tensor nor a fix. Unbounded on the CPU
    /// backends.
    pub largest_tensor: u64,
    /// The most bytes all tensors together may hold: the adopted device's
    /// [`GpuContext::device_memory`](crate::gpu::GpuContext::device_memory) (on Vulkan the
    /// largest device-local heap, on a software adapter the host's available memory), or
    /// else cubecl's `max_memory`. `None` on the CPU backends and where neither has a
    /// figure.
    pub memory: Option<u64>,
}

impl DeviceLimits {
    pub const UNBOUNDED: DeviceLimits = DeviceLimits { largest_tensor: u64::MAX, memory: None };
}

/// burn's runtime (cubecl) client of a wgpu `device`; `None` on the CPU backends.
fn cube_client(device: &Device) -> Option<burn::cubecl::client::Client> {
    let probe = Tensor::<1>::zeros([1], device);
    let fusion = probe.try_into_primitive::<burn::backend::Cube>().ok()?;
    Some(fusion.client.clone().resolve_tensor_float::<burn::backend::wgpu::CubeBackend>(fusion).client)
}

/// The limits of `device`, from the properties burn's runtime (cubecl) keeps for it.
pub fn device_limits(device: &Device) -> DeviceLimits {
    let Some(client) = cube_client(device) else { return DeviceLimits::UNBOUNDED };
    let memory = &client.properties().memory;
    let align = memory.alignment.max(1);
    let adopted = ADOPTED_MEMORY.get().copied().flatten();
    DeviceLimits { largest_tensor: memory.max_page_size / align * align, memory: adopted.or(memory.max_memory()) }
}

/// The bytes burn's allocator holds on a wgpu `device` now: every pool's pages on every
/// stream (the update's two halves run on two threads, each its own stream), in use or
/// not, after handing back what it can when `release_first`. The pools keep their pages
/// between uses, so after some work this is its peak, to a page. `None` on the CPU
/// backends.
pub fn reserved_memory(device: &Device, release_first: bool) -> anyhow::Result<Option<u64>> {
    let Some(client) = cube_client(device) else { return Ok(None) };
    if release_first {
        client.memory_cleanup().map_err(|e| anyhow::anyhow!("burn's allocator could not release memory: {e:?}"))?;
    }
    Ok(Some(client.memory_report(burn::cubecl::MemoryScope::Device).usage().bytes_reserved))
}

/// The inference device for a backend (add `.autodiff()` for training). For the GPU,
/// burn adopts the simulator's own wgpu device and queue (`env::gpu_context`),
/// so networks and factories share one device; a machine without a GPU gets the
/// simulator's error rather than a panic inside burn.
pub fn device(backend: Backend) -> anyhow::Result<Device> {
    match backend {
        Backend::Cpu => Ok(cpu_device(DEFAULT_CPU)),
        Backend::Gpu => {
            // burn registers a setup once per process; later calls reuse its device.
            static SHARED: std::sync::OnceLock<Result<Device, String>> = std::sync::OnceLock::new();
            SHARED
                .get_or_init(|| {
                    let ctx = crate::env::gpu_context().map_err(|e| format!("{e:#}"))?;
                    adopt(&ctx)
                })
                .clone()
                .map_err(|e| anyhow::anyhow!("the GPU backend: {e}"))
        }
    }
}
