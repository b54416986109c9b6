//! Criterion bench of one CPU step (observations included), in agent-steps.

mod support;

use criterion::{Criterion, criterion_group, criterion_main};
use lifters::sim::scenario;
use lifters::sim::vecenv::CpuVecEnv;

fn cpu_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("cpu_step");
    group.sample_size(20);
    for (name, factories) in [("paper-6", 64), ("paper-6", 1024), ("factory-64", 64)] {
        let s = scenario::load(name, 0).expect("built-in scenario");
        let mut env = CpuVecEnv::new(&s, factories).expect("env");
        support::bench_random_steps(&mut group, &s, &mut env, || {});
    }
    group.finish();
}

criterion_group!(benches, cpu_step);
criterion_main!(benches);
