//! Criterion benches of the GPU step, in simulated agent-steps. `gpu_step`: one decision
//! with random actions made on the host and uploaded (all kernels, observations
//! included, waited for but not read back). `gpu_step_resident`: the device-resident
//! step, actions already on the device and 8 decisions per submission, so that the
//! kernels are what is timed. `gpu_step_resident_unfused`: the same at the first size
//! measured, every kernel a dispatch of its own (`GpuLayout::unfused`), so that the fused
//! default is compared with it in one run. Skips cleanly when there is no GPU adapter. On
//! a software adapter (lavapipe) the sizes are small, since one step of 4096 factories
//! takes seconds.

mod support;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lifters::gpu::resident::ResidentActions;
use lifters::gpu::{GpuContext, GpuLayout, GpuOptions, GpuVecEnv};
use lifters::sim::scenario::{self, Scenario};
use lifters::sim::vecenv::VecEnv;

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
    let mut envs = vec![];
    for &(name, factories) in sizes {
        let s = scenario::load(name, 0).expect("built-in scenario");
        match GpuVecEnv::with_context(ctx.clone(), &s, factories, GpuOptions::default()) {
            Ok(env) => envs.push((s, env)),
            Err(e) => println!("gpu_step {name} × {factories}: skipped ({e:#})"),
        }
    }
    let mut group = c.benchmark_group("gpu_step");
    group.sample_size(10);
    for (s, env) in &mut envs {
        support::bench_random_steps(&mut group, s, env, || {
            ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("the GPU finishes the step");
            ctx.take_error().expect("the step ran without a GPU error");
        });
    }
    group.finish();
    let mut group = c.benchmark_group("gpu_step_resident");
    group.sample_size(10);
    for (s, env) in &mut envs {
        bench_resident(&mut group, s, env);
    }
    group.finish();
    // The first size measured, again unfused, after the fused environments are gone.
    let Some((s, first)) = envs.drain(..).next() else { return };
    let factories = first.factories();
    drop(first);
    let unfused = GpuOptions::from(GpuLayout { unfused: true, ..Default::default() });
    match GpuVecEnv::with_context(ctx.clone(), &s, factories, unfused) {
        Ok(mut env) => {
            let mut group = c.benchmark_group("gpu_step_resident_unfused");
            group.sample_size(10);
            bench_resident(&mut group, &s, &mut env);
            group.finish();
        }
        Err(e) => println!("gpu_step_resident_unfused {} × {factories}: skipped ({e:#})", s.config.name),
    }
}

const DECISIONS_PER_SUBMIT: u32 = 8;

fn bench_resident(group: &mut BenchmarkGroup<'_, WallTime>, s: &Scenario, env: &mut GpuVecEnv) {
    let actions = ResidentActions::random(env, 64);
    let agent_steps = env.factories() * s.lifters() * s.params.decision_period as usize;
    group.throughput(Throughput::Elements((agent_steps * DECISIONS_PER_SUBMIT as usize) as u64));
    let mut first = 0;
    group.bench_function(BenchmarkId::new(&s.config.name, env.factories()), |b| {
        b.iter(|| {
            actions.step(env, first, DECISIONS_PER_SUBMIT).expect("the resident step runs");
            first += DECISIONS_PER_SUBMIT as u64;
        })
    });
}

criterion_group!(benches, gpu_step);
criterion_main!(benches);
