//! The GPU path (docs/architecture.md#the-gpu-path): the factory's rules as WGSL compute kernels in `shaders/`,
//! one per rule of [`crate::sim::rules`] and named like it, stepped by [`GpuVecEnv`].

pub mod buffers;
pub mod context;
pub mod kernels;
pub mod options;
pub mod prelude;
pub mod resident;
pub mod vecenv;

pub use context::GpuContext;
pub use options::{GpuLayout, GpuOptions, LAYOUT_CHOICES, LayoutChoice, ObsStores};
pub use vecenv::{GpuVecEnv, KernelProfiler};
