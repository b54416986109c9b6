//! A trained policy at work: choosing actions, its file, and the evaluation harness.

pub mod eval;
pub mod policy;
