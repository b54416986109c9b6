//! GPU kernels against the CPU reference (docs/architecture.md#the-gpu-path). Without an adapter the GPU tests
//! print "skipped" and pass; `LIFTERS_REQUIRE_GPU=1` turns that into a failure. On a
//! machine without a GPU, Mesa's lavapipe runs them: `WGPU_BACKEND=vulkan`.

mod gpu_rollout;
mod helpers;
mod layout;
mod rollout;
mod rules;
mod support;
