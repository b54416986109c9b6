//! `lifters`: thousands of digital factories in which robot lifters carry bricks from
//! stock to trucks, each in its own Voronoi partition of the floor, among obstacles,
//! heavy machinery, moving machines and walking humans.
//!
//! The factory's rules live in [`systems`], one function per rule; [`vecenv::CpuVecEnv`]
//! steps many factories in parallel on the CPU.

pub mod broadphase;
pub mod cli;
pub mod consts;
pub mod demonstrator;
pub mod geometry;
pub mod gpu;
pub mod layout;
pub mod learn;
pub mod partition;
pub mod rays;
pub mod render;
pub mod rng;
pub mod scenario;
pub mod systems;
pub mod vecenv;
pub mod world;
