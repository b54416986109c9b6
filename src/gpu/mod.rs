//! The GPU path (DESIGN §3): the factory's rules as WGSL compute kernels in `shaders/`,
//! one per system of [`crate::systems`] and named like it, stepped by [`GpuVecEnv`].

pub mod context;
pub mod kernels;
pub mod vecenv;

pub use context::GpuContext;
pub use vecenv::{GpuOptions, GpuVecEnv, ObservationChunk};
