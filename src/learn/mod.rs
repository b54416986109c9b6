//! The learning stack (docs/architecture.md#learning): one shared policy for every lifter, trained with PPO or
//! discrete SAC, optionally helped by GAIL and behavioural cloning from the scripted
//! demonstrator's recorded episodes.
//!
//! Its rooms, each importing only from the ones listed before it:
//!
//! - [`data`]: the checksummed binary files, and the demonstrations recorded in them;
//! - [`nn`]: the networks ([`nn::model`], with the LSTM and Swish ops), Adam, the tensor
//!   helpers, the trainer's random numbers, and the burn device they run on;
//! - [`infer`]: a trained policy choosing actions, its file, and the evaluation harness;
//! - [`rollout`]: what every algorithm collects and reads: the rollout, its columns kept on
//!   the device, and the per-agent episode bookkeeping;
//! - [`algo`]: the algorithms (PPO, SAC, BC with DAgger) and the reward signals (GAIL,
//!   curiosity, shaping);
//! - [`train`]: the training loop, its config, and the run directory it writes (metrics,
//!   TensorBoard events, checkpoints, curves).
//!
//! A trained network is a burn module plus its [`nn::model::NetworkConfig`], and the same
//! code runs on the CPU backend or wgpu.

pub mod algo;
pub mod data;
pub mod infer;
pub mod nn;
pub mod rollout;
pub mod train;
