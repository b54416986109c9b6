//! One wgpu instance, adapter, device and queue, built once and shared by every GPU
//! vector environment (and, later, the trainer), with the compiled kernels cached.

use super::kernels::{ArraySizes, Grid, Pass};
use crate::sim::rules::Access;
use anyhow::Context as _;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// A compiled pass (one kernel, or several fused) and the layout of its one bind group.
pub struct Pipeline {
    pub pass: Pass<'static>,
    /// [`Pass::name`].
    pub name: String,
    /// How its threads sit in workgroups, which its dispatches follow.
    pub grid: Grid,
    pub layout: wgpu::BindGroupLayout,
    pub pipeline: wgpu::ComputePipeline,
}

pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pipelines: Mutex<HashMap<(String, ArraySizes), Arc<Pipeline>>>,
    /// Errors that no error scope caught (wgpu would panic on them by default).
    uncaptured: Arc<Mutex<Option<String>>>,
}

/// The features the device is opened with, from the adapter's. burn's wgpu runtime shares
/// this device (the trainer's networks) and decides what its kernels may use from the
/// adapter's features, so the device enables what the adapter has, as cubecl's own device
/// request does, but for two kinds: `MAPPABLE_PRIMARY_BUFFERS` (wgpu warns that it can
/// severely slow a GPU that does not share memory with the CPU) and the experimental
/// features. NVIDIA's drivers report some of those (cooperative matrices, mesh shaders),
/// and wgpu refuses a device that asks for them without an unsafe opt-in, which cubecl
/// gives for its SPIR-V passthrough and we have no use for: burn's WGSL kernels and ours
/// use none of them.
pub fn device_features(adapter: wgpu::Features) -> wgpu::Features {
    adapter.difference(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS | wgpu::Features::all_experimental_mask())
}

/// The features that burn's kernels use (cubecl reads them from the adapter, not the
/// device; it writes timestamps in encoders too) and the kernel profiler's pass
/// timestamps, of those the adapter has: the second request where a device with every
/// feature does not open, as a driver may refuse a combination of extensions that it
/// reports one by one.
pub fn essential_features(adapter: wgpu::Features) -> wgpu::Features {
    use wgpu::Features as F;
    adapter.intersection(
        F::SHADER_F16
            | F::SHADER_F64
            | F::SHADER_INT64
            | F::SHADER_FLOAT32_ATOMIC
            | F::SUBGROUP
            | F::TIMESTAMP_QUERY
            | F::TIMESTAMP_QUERY_INSIDE_ENCODERS,
    )
}

/// `WGPU_BACKEND` names only backends that wgpu knows. wgpu skips a name it does not
/// know with a log line that nobody sees, so a typo ended in "no GPU adapter found".
fn check_backend_list(list: &str) -> anyhow::Result<()> {
    for name in list.split(',') {
        anyhow::ensure!(
            !wgpu::Backends::from_comma_list(name).is_empty(),
            "WGPU_BACKEND={list}: `{}` is not a wgpu backend (vulkan, metal, dx12, gl, webgpu)",
            name.trim()
        );
    }
    Ok(())
}

impl GpuContext {
    /// The adapter wgpu picks by default (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME` and
    /// `WGPU_POWER_PREF` steer it), with a device that has all of the adapter's limits:
    /// wgpu's defaults would cap storage bindings far below what 65 536 factories need.
    pub fn new() -> anyhow::Result<Arc<Self>> {
        pollster::block_on(Self::create())
    }

    async fn create() -> anyhow::Result<Arc<Self>> {
        if let Ok(list) = std::env::var("WGPU_BACKEND") {
            check_backend_list(&list)?;
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = match wgpu::util::initialize_adapter_from_env(&instance, None).await {
            Ok(a) => a,
            Err(_) => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env()
                        .unwrap_or(wgpu::PowerPreference::HighPerformance),
                    ..Default::default()
                })
                .await
                .context(
                    "no GPU adapter found (on a machine without a GPU, install Mesa's lavapipe: mesa-vulkan-drivers)",
                )?,
        };
        let info = adapter.get_info();
        let request = |features| {
            adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("lifters"),
                required_features: features,
                required_limits: adapter.limits(),
                ..Default::default()
            })
        };
        let (device, queue) = match request(device_features(adapter.features())).await {
            Ok(opened) => opened,
            Err(e) => {
                let essential = essential_features(adapter.features());
                eprintln!(
                    "warning: no device with every feature of {} ({}); asking for {essential:?} alone",
                    info.name,
                    e.to_string().replace('\n', " ")
                );
                request(essential).await.with_context(|| format!("cannot open a device on {}", info.name))?
            }
        };
        let ctx = GpuContext {
            instance,
            adapter,
            device,
            queue,
            info,
            pipelines: Mutex::new(HashMap::new()),
            uncaptured: Arc::new(Mutex::new(None)),
        };
        ctx.catch_uncaptured_errors();
        Ok(Arc::new(ctx))
    }

    /// Makes an error that escapes every error scope wait for [`take_error`](Self::take_error)
    /// instead of panicking, wgpu's default. Called again once burn has adopted the device
    /// (`learn::nn::device`): cubecl installs its own handler then, which panics.
    pub fn catch_uncaptured_errors(&self) {
        let slot = self.uncaptured.clone();
        self.device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
            if s.is_none() {
                *s = Some(e.to_string().replace('\n', " "));
            }
        }));
    }

    /// "name (backend)" of the adapter.
    pub fn describe(&self) -> String {
        format!("{} ({:?})", self.info.name, self.info.backend)
    }

    pub fn limits(&self) -> wgpu::Limits {
        self.device.limits()
    }

    /// The most bytes one storage binding can see: the largest a chunk's field may be, and
    /// the largest tensor burn can make here (cubecl caps its memory pages at the same).
    pub fn largest_binding(&self) -> u64 {
        let l = self.limits();
        l.max_storage_buffer_binding_size.min(l.max_buffer_size)
    }

    /// The bytes of memory the device has: the largest device-local memory heap of a
    /// Vulkan adapter, `None` on other backends. wgpu reports no memory size, and burn's
    /// runtime reads this one only in builds with its SPIR-V compiler, which this crate
    /// does not build. A software adapter's memory is the host's: lavapipe reports a heap
    /// of 2 GiB whatever the host has, and allocates past it (tried: 4 GiB of buffers), so
    /// there the figure is the host's available memory.
    pub fn device_memory(&self) -> Option<u64> {
        if self.info.device_type == wgpu::DeviceType::Cpu {
            return crate::sim::vecenv::available_memory();
        }
        // VK_MEMORY_HEAP_DEVICE_LOCAL_BIT, from the Vulkan specification.
        const DEVICE_LOCAL: u32 = 0x1;
        // SAFETY: the guard borrows the live adapter for this call only, and the physical
        // device queried is the adapter's own, of the instance it is queried through.
        unsafe {
            let hal = self.adapter.as_hal::<wgpu::hal::api::Vulkan>()?;
            let instance = hal.shared_instance().raw_instance();
            let p = instance.get_physical_device_memory_properties(hal.raw_physical_device());
            p.memory_heaps
                .iter()
                .take(p.memory_heap_count as usize)
                .filter(|h| h.flags.as_raw() & DEVICE_LOCAL != 0)
                .map(|h| h.size)
                .max()
        }
    }

    /// The first error that escaped every error scope since the last call, as an error.
    pub fn take_error(&self) -> anyhow::Result<()> {
        let mut s = self.uncaptured.lock().unwrap_or_else(|p| p.into_inner());
        match s.take() {
            Some(e) => anyhow::bail!("uncaptured GPU error (the simulator's or burn's): {e}"),
            None => Ok(()),
        }
    }

    /// Runs `body` inside validation and out-of-memory error scopes, turning what they
    /// catch into an error naming `what`.
    pub fn checked<R>(&self, what: &str, body: impl FnOnce() -> R) -> anyhow::Result<R> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let r = body();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = v.or(o) {
            anyhow::bail!("{what}: {}", e.to_string().replace('\n', " "));
        }
        self.take_error()?;
        Ok(r)
    }

    /// The pass compiled for a scenario's array sizes (on first use, then shared).
    pub fn pipeline(&self, pass: &Pass<'static>, sizes: ArraySizes) -> anyhow::Result<Arc<Pipeline>> {
        let key = (pass.name(), sizes);
        if let Some(p) = self.pipelines.lock().unwrap_or_else(|p| p.into_inner()).get(&key) {
            return Ok(p.clone());
        }
        let source = pass.compose(&sizes)?;
        let p = Arc::new(self.checked(&format!("compiling kernel {}", key.0), || self.compile(pass, &sizes, source))?);
        self.pipelines.lock().unwrap_or_else(|p| p.into_inner()).insert(key, p.clone());
        Ok(p)
    }

    /// `source`: the pass's composed WGSL ([`Pass::compose`]) for `sizes`.
    fn compile(&self, pass: &Pass<'static>, sizes: &ArraySizes, source: String) -> Pipeline {
        let d = &self.device;
        let grid = pass.grid(sizes);
        let (name, entry) = (pass.name(), pass.entry());
        let label = Some(name.as_str());
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label,
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = pass
            .all_bindings()
            .into_iter()
            .map(|(b, access)| wgpu::BindGroupLayoutEntry {
                binding: b.binding(),
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: if b.is_uniform(sizes.uniform_scene) {
                        wgpu::BufferBindingType::Uniform
                    } else {
                        wgpu::BufferBindingType::Storage { read_only: access == Access::Read }
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label, entries: &entries });
        let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label,
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label,
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(&entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                // The staged observation rows are read only where a thread of the
                // workgroup wrote its whole row first (Pass::staged_obs_entry_point), so
                // zeroing them on entry would be a memset and a barrier for nothing.
                zero_initialize_workgroup_memory: !matches!(grid, Grid::ObsRows(_)),
                ..Default::default()
            },
            cache: None,
        });
        Pipeline { pass: pass.clone(), name, grid, layout, pipeline }
    }
}

#[cfg(test)]
mod tests {
    use super::{check_backend_list, device_features, essential_features};
    use wgpu::Features;

    #[test]
    fn a_backend_name_wgpu_does_not_know_is_named() {
        for ok in ["vulkan", "Vulkan, gl", "vk,metal,dx12,webgpu"] {
            check_backend_list(ok).unwrap();
        }
        let e = check_backend_list("vulkan,vulkn").unwrap_err().to_string();
        assert_eq!(e, "WGPU_BACKEND=vulkan,vulkn: `vulkn` is not a wgpu backend (vulkan, metal, dx12, gl, webgpu)");
        assert!(check_backend_list("").is_err());
    }

    /// An adapter reporting everything, as NVIDIA's drivers report cooperative matrices and
    /// mesh shaders: the device asks for none of the experimental features (wgpu would
    /// refuse it) and for every other feature but `MAPPABLE_PRIMARY_BUFFERS`.
    #[test]
    fn the_device_asks_for_no_experimental_feature() {
        let asked = device_features(Features::all());
        assert!(Features::all_experimental_mask().contains(Features::EXPERIMENTAL_COOPERATIVE_MATRIX));
        assert_eq!(asked.intersection(Features::all_experimental_mask()), Features::empty());
        let expected =
            Features::all().difference(Features::all_experimental_mask() | Features::MAPPABLE_PRIMARY_BUFFERS);
        assert_eq!(asked, expected);
        assert!(asked.contains(Features::SHADER_F16 | Features::TIMESTAMP_QUERY));
    }

    /// The second request keeps what burn's kernels and the profiler use, takes nothing the
    /// adapter lacks and nothing the first request would not have taken.
    #[test]
    fn the_second_request_keeps_what_burn_and_the_profiler_use() {
        let all = essential_features(Features::all());
        assert!(all.contains(
            Features::SHADER_F16
                | Features::SHADER_INT64
                | Features::SUBGROUP
                | Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
        ));
        assert!(device_features(Features::all()).contains(all));
        let adapter = Features::TIMESTAMP_QUERY | Features::SHADER_F16 | Features::DEPTH_CLIP_CONTROL;
        assert_eq!(essential_features(adapter), Features::TIMESTAMP_QUERY | Features::SHADER_F16);
    }
}
