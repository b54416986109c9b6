//! Criterion bench of one CPU step (observations included), in agent-steps.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lifters::scenario;
use lifters::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};

fn cpu_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("cpu_step");
    group.sample_size(20);
    for (name, factories) in [("paper-6", 64), ("paper-6", 1024), ("factory-64", 64)] {
        let s = scenario::load(name, 0).expect("built-in scenario");
        let mut env = CpuVecEnv::new(&s, factories).expect("env");
        let agents = factories * s.lifters();
        let mut actions = vec![0u32; agents];
        let mut t = 0;
        group.throughput(Throughput::Elements(agents as u64));
        group.bench_function(BenchmarkId::new(name, factories), |b| {
            b.iter(|| {
                random_actions(&s, factories, t, &mut actions);
                t += 1;
                env.step(Actions::Discrete(&actions)).expect("valid actions");
            })
        });
    }
    group.finish();
}

criterion_group!(benches, cpu_step);
criterion_main!(benches);
