//! The factory itself (docs/architecture.md#the-factory): its constants, the shared struct layouts, the state,
//! the scenarios, the rules in step order and the CPU vector environment. Nothing here
//! knows about WGSL, the GPU, learning or the command line; those build on it.

pub mod consts;
pub mod fma;
pub mod geometry;
pub mod layout;
pub mod rng;
pub mod rules;
pub mod scenario;
pub mod state;
pub mod vecenv;
