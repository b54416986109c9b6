//! `lifters`: thousands of digital factories in which robot lifters carry bricks from
//! stock to trucks, each in its own Voronoi partition of the floor, among obstacles,
//! heavy machinery, moving machines and walking humans.
//!
//! - [`sim`]: the factory itself — constants, shared layouts, the state, scenarios, the
//!   rules in step order (one file each, the CPU twins of `shaders/`) and the CPU vector
//!   environment. It knows nothing of the modules below.
//! - [`gpu`]: the same rules as WGSL kernels, stepped by `GpuVecEnv`.
//! - [`demonstrator`]: the scripted expert.
//! - [`env`](mod@env): the simulation path, building environments, one rollout loop for any actor.
//! - [`gym`]: Gymnasium's view of a vector environment (auto-reset modes, final
//!   observations, episode statistics), which the Python API in `python/` wraps.
//! - [`learn`]: PPO, SAC, GAIL, BC and the trainer on burn.
//! - [`render`]: pictures and animations.
//! - [`experiment`]: the paper's whole evaluation from one spec: matrix, faults, scaling,
//!   figures and report.
//!
//! The command line (`src/cli/`) is the binary's, on top of all of these.

pub mod demonstrator;
pub mod env;
pub mod experiment;
pub mod gpu;
pub mod gym;
pub mod learn;
pub mod render;
pub mod sim;
