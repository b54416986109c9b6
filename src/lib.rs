//! `lifters`: thousands of digital factories in which robot lifters carry bricks from
//! stock to trucks, each in its own Voronoi partition of the floor, among obstacles,
//! heavy machinery, moving machines and walking humans.
//!
//! The modules, each using only those listed before it (`tests/integration/layering.rs`
//! checks that no two refer to each other):
//!
//! - [`sim`]: the factory itself — constants, shared layouts, the state, scenarios, the
//!   rules in step order (one file each, the CPU twins of `shaders/`) and the CPU vector
//!   environment.
//! - [`gpu`]: the same rules as WGSL kernels, stepped by `GpuVecEnv`.
//! - [`demonstrator`]: the scripted expert.
//! - [`env`](mod@env): the simulation path, building environments, one rollout loop for
//!   any actor, and Gymnasium's view of a vector environment ([`env::gym`]), which the
//!   Python API in `python/` wraps.
//! - [`render`]: pictures, animations and the colours the plots share.
//! - [`learn`]: PPO, SAC, GAIL, BC and the trainer on burn.
//! - [`experiment`]: the paper's whole evaluation from one spec: matrix, faults, scaling,
//!   figures and report.
//! - [`choice`]: enums picked by name, which the command line lists without its own copy.
//!
//! The command line (`src/cli/`) is the binary's, on top of all of these: the library
//! derives nothing of clap and names no flag.

pub mod choice;
pub mod demonstrator;
pub mod env;
pub mod experiment;
pub mod gpu;
pub mod learn;
pub mod render;
pub mod sim;
