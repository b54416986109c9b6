//! Every CPU integration test in one executable: each test file linked on its own cost
//! burn and wgpu a link apiece, and one pool of tests keeps both CI cores busy where
//! separate executables ran one at a time. (`tests/no_alloc.rs` stays apart: it installs
//! a counting global allocator. The GPU tests are in `kernels-tests/`.)

mod cli;
mod demonstrator;
mod drivers;
mod experiment;
mod imitation;
mod layering;
mod learn_cli;
mod learning;
mod rules;
mod shared_floor;
mod support;
mod world;
