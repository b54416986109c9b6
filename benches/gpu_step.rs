//! Criterion bench of one GPU step (all kernels, observations included, waited for but not
//! read back), in agent-steps. Skips cleanly when there is no GPU adapter. On a software
//! adapter (lavapipe) the sizes are small, since one step of 4096 factories takes seconds.

mod support;

use criterion::{Criterion, criterion_group, criterion_main};
use lifters::gpu::{GpuContext, GpuOptions, GpuVecEnv};
use lifters::sim::scenario;

fn gpu_step(c: &mut Criterion) {
    let ctx = match GpuContext::new() {
        Ok(ctx) => ctx,
        Err(e) => {
            println!("gpu_step: skipped ({e:#})");
            return;
        }
    };
    let software = ctx.info.device_type == wgpu::DeviceType::Cpu;
    let sizes: &[(&str, usize)] = if software {
        &[("paper-6", 256), ("paper-6", 1024), ("factory-64", 16)]
    } else {
        &[("paper-6", 4096), ("paper-6", 65_536), ("factory-64", 4096)]
    };
    println!("gpu_step on {}", ctx.describe());
    let mut group = c.benchmark_group("gpu_step");
    group.sample_size(10);
    for &(name, factories) in sizes {
        let s = scenario::load(name, 0).expect("built-in scenario");
        let mut env = match GpuVecEnv::with_context(ctx.clone(), &s, factories, GpuOptions::default()) {
            Ok(env) => env,
            Err(e) => {
                println!("gpu_step {name} × {factories}: skipped ({e:#})");
                continue;
            }
        };
        let ctx = env.context().clone();
        support::bench_random_steps(&mut group, &s, &mut env, || {
            ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("the GPU finishes the step");
            ctx.take_error().expect("the step ran without a GPU error");
        });
    }
    group.finish();
}

criterion_group!(benches, gpu_step);
criterion_main!(benches);
