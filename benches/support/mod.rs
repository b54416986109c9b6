//! What the step benches share: random actions for every lifter, in agent-steps.

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Throughput};
use lifters::sim::scenario::Scenario;
use lifters::sim::vecenv::{Actions, VecEnv, random_actions};

/// Benches `env.step` with fresh random actions each iteration; `finish` runs after each
/// step (the GPU bench waits for the queue there).
pub fn bench_random_steps(
    group: &mut BenchmarkGroup<'_, WallTime>,
    s: &Scenario,
    env: &mut dyn VecEnv,
    mut finish: impl FnMut(),
) {
    let factories = env.factories();
    let agents = factories * s.lifters();
    let mut actions = vec![0u32; agents];
    let mut t = 0;
    // Simulated agent-steps: each decision runs `decision_period` steps of every agent.
    group.throughput(Throughput::Elements((agents * s.params.decision_period as usize) as u64));
    group.bench_function(BenchmarkId::new(&s.config.name, factories), |b| {
        b.iter(|| {
            random_actions(s, factories, t, &mut actions);
            t += 1;
            env.step(Actions::Discrete(&actions)).expect("valid actions");
            finish();
        })
    });
}
