//! The WGSL kernels, one per rule of [`crate::sim::rules`]: which buffers each binds and
//! how many threads it runs per factory come from the rule's spec, and its shader is
//! composed from the generated prelude, the shared helpers and its own file in
//! `shaders/`, named like the rule.
//!
//! Kernel `<name>` lives in `shaders/<name>.wgsl`, which holds only the rule, for one
//! thread:
//!
//! - `fn <name>_at(f: u32, i: u32, id: u32)` for a kernel with a thread per entity: `f` is
//!   the factory within the chunk, `i` the entity within the factory (lifter, human,
//!   machine or brick, as [`Threads`] says; the shader may name it `h`, `m`, `j`…),
//!   and `id = f * n + i` the thread's index in the chunk, which also indexes the
//!   per-entity buffers;
//! - `fn <name>_at(f: u32)` for a kernel with a thread per factory ([`Threads::Factory`]).
//!
//! [`Kernel::compose`] generates the entry point, `@compute fn <name>`: it computes the
//! thread's index, returns when it lies beyond the chunk's `factories * n` threads (`n`
//! from the kernel's [`Threads`]) and calls the body. A shader therefore declares no
//! `@compute` entry of its own; composing one that does, or that lacks its body function,
//! fails with an error naming the kernel. Helpers in `shaders/lib/` other than
//! `common.wgsl` touch bindings, so a kernel includes one only when it calls it.
//!
//! A step dispatches [`Pass`]es: one kernel, or consecutive kernels that the same threads
//! may run one body after another ([`may_follow`], [`plan_passes`]), composed into one
//! module with one generated entry point that calls each body in turn.
//!
//! Observations are written through `put_obs(at, v)`, never by indexing `obs`, so that
//! the pass's layout decides how they reach memory: a store in place, or with
//! [`ArraySizes::staged_obs_rows`] a row of the workgroup's stage, which the entry point
//! stores after a barrier ([`Grid::ObsRows`]; its bounds check skips the bodies rather
//! than returning, so every thread reaches the barrier).
//!
//! A rule may have a second layout in `shaders/variants/<name>_<layout>.wgsl`, compiled
//! when an [`ArraySizes`] option asks for it and checked against the same CPU twin:
//! `cast_rays_per_ray.wgsl`, `fn cast_rays_at(f: u32, block: u32, lid: u32)` for a
//! workgroup per block of a factory's lifters and a thread per ray ([`Grid::RayBlocks`]).
//!
//! The parts: the kernel table (`table.rs`), what a pass is compiled with (`sizes.rs`), the
//! fusion planner (`plan.rs`), the composer (`compose.rs`) with its generated entry points
//! (`entry.rs`), and the reading of WGSL as text that they share (`scan.rs`).
//!
//! [`Threads`]: crate::sim::rules::Threads
//! [`Threads::Factory`]: crate::sim::rules::Threads::Factory

mod compose;
mod entry;
mod plan;
mod scan;
mod sizes;
mod table;

pub use plan::{Pass, may_follow, plan_passes};
pub use sizes::{ArraySizes, Grid, MAX_RAY_BLOCK_THREADS, RayBlocks, WORKGROUP};
pub use table::{COMMON, KERNELS, Kernel, SHARE, kernel};
