//! Which burn device the networks live on.
//!
//! `--backend cpu` uses one of burn's two pure-Rust CPU backends. Both were measured on
//! this project's network sizes (`lifters bench-nn`, numbers in `docs/learning.md`) and the
//! faster one is [`DEFAULT_CPU`]. `--backend gpu` uses burn's wgpu backend.

use crate::cli::Backend;
use burn::prelude::*;

/// burn's CPU backends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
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

/// The inference device for a backend (add `.autodiff()` for training). The GPU is checked
/// for first, so that a machine without one gets an error rather than a panic inside burn.
pub fn device(backend: Backend) -> anyhow::Result<Device> {
    match backend {
        Backend::Cpu => Ok(cpu_device(DEFAULT_CPU)),
        Backend::Gpu => {
            let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
            let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                ..Default::default()
            }));
            anyhow::ensure!(adapter.is_ok(), "--backend gpu: no GPU adapter found (install a Vulkan driver, or use --backend cpu)");
            Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice))
        }
    }
}
