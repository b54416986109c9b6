//! Free-running rollouts: the GPU environment and the CPU reference stepped side by side
//! for 1000 steps (200 decisions of the default period 5, or 1000 of period 1) under
//! seeded actions, with faults on and episodes of 300 steps, so that every factory
//! auto-resets three times. Rewards, events and dones are compared after every decision,
//! the whole state (observations within 1e-5) every 100 decisions and at the end.

use crate::support::*;
use lifters::gpu::{GpuContext, GpuLayout, GpuOptions, GpuVecEnv, LAYOUT_CHOICES, ObsStores};
use lifters::sim::layout::EventTotals;
use lifters::sim::scenario::{self, Scenario, ScenarioConfig};
use lifters::sim::state::Field;
use lifters::sim::vecenv::{CpuVecEnv, VecEnv};
use std::sync::Arc;
use std::time::Instant;

fn check_step(cpu: &mut dyn VecEnv, gpu: &mut dyn VecEnv, label: &str) -> Result<(), String> {
    let n = cpu.lifters();
    let e = |x: anyhow::Error| format!("{label}: {x:#}");
    let (cr, gr) = (cpu.rewards().map_err(e)?.to_vec(), gpu.rewards().map_err(e)?.to_vec());
    for (k, (a, b)) in cr.iter().zip(&gr).enumerate() {
        if (a - b).abs() > 1e-5 {
            return Err(format!("{label}: factory {}, lifter {}, field reward: cpu {a} gpu {b}", k / n, k % n));
        }
    }
    let (ce, ge) = (cpu.events().map_err(e)?.to_vec(), gpu.events().map_err(e)?.to_vec());
    for (k, (a, b)) in ce.iter().zip(&ge).enumerate() {
        if a != b {
            return Err(format!("{label}: factory {}, lifter {}, field events: cpu {a:?} gpu {b:?}", k / n, k % n));
        }
    }
    let (cd, gd) = (cpu.dones().map_err(e)?, gpu.dones().map_err(e)?);
    if let Some(f) = (0..cd.len()).find(|&f| cd[f] != gd[f]) {
        return Err(format!("{label}: factory {f}, field clock.done: cpu {} gpu {}", cd[f], gd[f]));
    }
    Ok(())
}

/// How often, over a rollout, one lifter began a contact of one kind twice within one
/// decision: the contact began, ended and began again between two observations.
fn contacts_renewed_within_a_decision(before: &[EventTotals], after: &[EventTotals]) -> usize {
    let kinds = |t: &EventTotals| {
        [t.contact_wall, t.contact_obstacle, t.contact_machine, t.contact_truck, t.contact_human, t.contact_lifter]
    };
    before.iter().zip(after).map(|(a, b)| kinds(a).iter().zip(kinds(b)).filter(|(x, y)| y - *x >= 2).count()).sum()
}

/// Steps the two paths side by side as the module says, the GPU's built with `opts`; a
/// layout that is timing only ([`lifters::gpu::LayoutChoice::timing_only`]) is compared
/// on every field but the observations. Returns how often a contact began twice within
/// a decision.
fn rollout(name: &str, factories: usize, decisions: u32, opts: GpuOptions, tweak: fn(&mut ScenarioConfig)) -> usize {
    let layout: String = opts.layout.choices().map(|c| format!(" with {}", c.says)).collect();
    let test = format!(
        "{name} rollout{layout}{}",
        match opts.max_fused_storage_buffers {
            Some(n) => format!(" fused to {n} storage buffers"),
            None => String::new(),
        }
    );
    let fields: Vec<Field> = if opts.layout.choices().any(|c| c.timing_only) {
        Field::ALL.iter().copied().filter(|&f| f != Field::Obs).collect()
    } else {
        Field::ALL.to_vec()
    };
    let Some(ctx) = gpu(&test) else { return 0 };
    let start = Instant::now();
    let s = faulty_with(name, 7, 300, tweak);
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    let mut gpu = GpuVecEnv::with_context(ctx, &s, factories, opts).unwrap();
    let full = |cpu: &mut CpuVecEnv, gpu: &mut GpuVecEnv, label: &str| {
        let (c, g) = (cpu.world().unwrap().clone(), gpu.world().unwrap());
        compare(&s, &c, g, &fields, label).unwrap_or_else(|e| panic!("{e}"));
    };
    full(&mut cpu, &mut gpu, &format!("{test}, after the reset"));
    let (mut resets, mut renewed) = (0, 0);
    for t in 0..decisions {
        let a = action_words(&s, factories, t);
        let before = cpu.world().unwrap().totals.clone();
        step_words(&mut cpu, &a).unwrap();
        step_words(&mut gpu, &a).unwrap();
        renewed += contacts_renewed_within_a_decision(&before, &cpu.world().unwrap().totals);
        let label = format!("{test}, decision {}", t + 1);
        check_step(&mut cpu, &mut gpu, &label).unwrap_or_else(|e| panic!("{e}"));
        resets += cpu.dones().unwrap().iter().filter(|&&d| d == 1).count();
        if (t + 1) % 100 == 0 || t + 1 == decisions {
            full(&mut cpu, &mut gpu, &label);
        }
    }
    assert!(resets >= factories, "{test}: only {resets} episode ends in {decisions} decisions");
    let w = cpu.world().unwrap();
    let delivered: u32 = w.stats.iter().map(|x| x.delivered).sum();
    let picks: u32 = w.totals.iter().map(|x| x.picks).sum();
    eprintln!(
        "{test}: {factories} factories × {} lifters × {decisions} decisions in {:.1} s; {picks} picks, {delivered} deliveries, {resets} resets",
        s.lifters(),
        start.elapsed().as_secs_f64()
    );
    renewed
}

#[test]
fn rollout_paper_6() {
    // Three chunks, so the RNG's global factory index is exercised across chunk bounds.
    rollout("paper-6", 256, 200, GpuOptions { max_chunk_factories: Some(100), ..Default::default() }, |_| {});
}

/// The shared floor, where contacts also begin and end within one held decision (a human
/// or a lifter moves out of the way and back), and its largest size.
#[test]
fn rollout_shared_6() {
    let renewed =
        rollout("shared-6", 128, 200, GpuOptions { max_chunk_factories: Some(50), ..Default::default() }, |_| {});
    if gpu("shared-6 renewed contacts").is_some() {
        assert!(renewed > 0, "no contact began twice within a decision: the case is not exercised");
    }
    rollout("shared-64", 2, 100, GpuOptions::default(), |_| {});
}

#[test]
fn rollout_factory_64() {
    rollout("factory-64", 2, 200, GpuOptions::default(), |_| {});
}

#[test]
fn rollout_random_6() {
    rollout("random-6", 32, 200, GpuOptions::default(), |_| {});
}

/// Each layout choice alone (`LAYOUT_CHOICES`: what `lifters bench --<flag>` selects and
/// `benches/gpu-check.sh` times against the default), in the default rollout of paper-6;
/// the tests below add the cases one layout needs.
#[test]
fn rollout_with_each_layout_choice() {
    for c in LAYOUT_CHOICES {
        rollout("paper-6", 32, 200, GpuLayout::with(c).into(), |_| {});
    }
}

/// The kernels with their loops compiled to the scenario's counts, beyond paper-6's 6
/// lifters: 64, and one ray and one neighbour slot.
#[test]
fn rollout_with_constant_counts() {
    let counted = GpuOptions::from(GpuLayout { constant_counts: true, ..Default::default() });
    rollout("factory-64", 2, 100, counted, |_| {});
    rollout("paper-4", 8, 100, counted, |c| (c.observations.rays, c.observations.neighbour_slots) = (1, 1));
}

/// `cast_rays` with a thread per ray (`benches/gpu-check.sh` times it against the
/// default), alone and with constant counts: 6 lifters in one workgroup, 64 in four, and
/// one ray.
#[test]
fn rollout_with_a_thread_per_ray() {
    let per_ray = GpuLayout { ray_threads: true, ..Default::default() };
    rollout(
        "paper-6",
        32,
        200,
        GpuOptions { max_chunk_factories: Some(20), layout: per_ray, ..Default::default() },
        |_| {},
    );
    rollout("factory-64", 2, 100, per_ray.into(), |_| {});
    rollout("paper-4", 8, 100, GpuLayout { constant_counts: true, ..per_ray }.into(), |c| c.observations.rays = 1);
}

/// Building an environment with `opts` fails with one line that says `says`.
fn assert_refused(ctx: &Arc<GpuContext>, s: &Scenario, opts: GpuOptions, says: &str, test: &str) {
    let e = GpuVecEnv::with_context(ctx.clone(), s, 4, opts).err();
    let e = format!("{:#}", e.unwrap_or_else(|| panic!("{test}: {opts:?} was not refused")));
    assert!(!e.contains('\n') && e.contains(says), "{test}: {e}");
}

/// The observation stores skipped (`ObsStores::Skipped`, timing only, as
/// `benches/gpu-check.sh` runs it), refused where the observations would be written in
/// two passes (unfused, or a thread per ray); in three chunks, every field but the observations
/// equals the CPU's, so the knockout changes nothing else; each lifter's thread stores, at
/// its own index of its chunk, the sum of the observation the CPU made for it, so every
/// element is still computed; and the rest of the observations stay as allocated (zero).
#[test]
fn rollout_with_the_observation_stores_skipped() {
    let test = "paper-6 rollout with the observation stores skipped";
    let Some(ctx) = gpu(test) else { return };
    let factories = 24;
    let s = faulty_with("paper-6", 7, 300, |_| {});
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    let skip = GpuLayout { obs_stores: ObsStores::Skipped, ..Default::default() };
    let opts = GpuOptions { layout: skip, max_chunk_factories: Some(10), ..Default::default() };
    for split in [GpuLayout { unfused: true, ..skip }, GpuLayout { ray_threads: true, ..skip }] {
        let split = GpuOptions { layout: split, ..opts };
        assert_refused(&ctx, &s, split, "skipping the observation stores", test);
    }
    let mut gpu = GpuVecEnv::with_context(ctx, &s, factories, opts).unwrap();
    assert!(gpu.pass_names().iter().any(|p| p.starts_with("observe+cast_rays")), "{test}: {:?}", gpu.pass_names());
    let chunks = gpu.chunks();
    assert_eq!(chunks.len(), 3, "{test}");
    let not_obs: Vec<Field> = Field::ALL.iter().copied().filter(|&f| f != Field::Obs).collect();
    let (n, len) = (s.lifters(), s.obs_len());
    for t in 0..60 {
        let a = action_words(&s, factories, t);
        step_words(&mut cpu, &a).unwrap();
        step_words(&mut gpu, &a).unwrap();
        let label = format!("{test}, decision {}", t + 1);
        let c = cpu.world().unwrap().clone();
        let g = gpu.world().unwrap();
        compare(&s, &c, g, &not_obs, &label).unwrap_or_else(|e| panic!("{e}"));
        for chunk in &chunks {
            let sums = &g.obs[chunk.start * n * len..chunk.end * n * len];
            let stored = sums[chunk.len() * n..].iter().position(|&x| x != 0.0);
            assert_eq!(stored, None, "{label}: an observation was stored in factories {chunk:?}");
            for (id, &sum) in sums[..chunk.len() * n].iter().enumerate() {
                let agent = chunk.start * n + id;
                let want: f32 = c.obs[agent * len..(agent + 1) * len].iter().sum();
                assert!(
                    (sum - want).abs() <= 1e-3 * want.abs().max(1.0),
                    "{label}: factory {}, lifter {}: the stored sum is {} where the CPU's observation sums to {want}",
                    agent / n,
                    agent % n,
                    sum
                );
            }
        }
    }
}

/// The observation stores staged in workgroup memory (`ObsStores::Staged`, which
/// `benches/gpu-check.sh` times against the default), refused where the observations
/// would be written in two passes; in three
/// chunks of 8 factories, so that each chunk's last workgroup is part full, the whole
/// state, every observation included, equals the CPU's after every decision; and in
/// free-running rollouts of 6 lifters, in chunks whose two-dimensional fold launches a
/// workgroup past the end, and of 64 with constant counts.
#[test]
fn rollout_with_the_observation_stores_staged() {
    let test = "paper-6 rollout with the observation stores staged";
    let Some(ctx) = gpu(test) else { return };
    let factories = 24;
    let s = faulty_with("paper-6", 7, 300, |_| {});
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    let staged = GpuLayout { obs_stores: ObsStores::Staged, ..Default::default() };
    let opts = GpuOptions { layout: staged, max_chunk_factories: Some(10), ..Default::default() };
    for (refused, says) in [
        (GpuLayout { unfused: true, ..staged }, "staging the observation stores needs one pass"),
        (GpuLayout { ray_threads: true, ..staged }, "observation stores are staged for a thread per lifter only"),
    ] {
        assert_refused(&ctx, &s, GpuOptions { layout: refused, ..opts }, says, test);
    }
    let mut gpu = GpuVecEnv::with_context(ctx, &s, factories, opts).unwrap();
    let rows = gpu.array_sizes().staged_obs_rows as usize;
    let per_chunk: Vec<usize> = gpu.chunks().iter().map(|c| c.len() * s.lifters()).collect();
    assert_eq!(per_chunk, [48, 48, 48], "{test}");
    assert!(rows > 0 && 48 % rows != 0, "{test}: {rows} rows a workgroup leave none part full");
    for t in 0..60 {
        let a = action_words(&s, factories, t);
        step_words(&mut cpu, &a).unwrap();
        step_words(&mut gpu, &a).unwrap();
        let c = cpu.world().unwrap().clone();
        compare(&s, &c, gpu.world().unwrap(), Field::ALL, &format!("{test}, decision {}", t + 1))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    // Chunks of 96 lifters folded into rows of two workgroups: with 32 lifters a
    // workgroup (lavapipe), the fourth workgroup lies past the chunk and stores nothing.
    let folded = GpuOptions {
        max_chunk_factories: Some(16),
        max_workgroups_per_dimension: Some(2),
        layout: staged,
        ..Default::default()
    };
    rollout("paper-6", 32, 200, folded, |_| {});
    rollout("factory-64", 2, 100, GpuLayout { constant_counts: true, ..staged }.into(), |_| {});
}

/// The partial fusions of a device that allows fewer storage buffers in one pass:
/// `apply_faults+advance_clock` (13), then `reset_factories` alone, and
/// `observe+cast_rays` (16), then `mask_moves` alone. The scenario's arrays stay in
/// storage buffers, where these counts hold (in uniform buffers, 16 fuse every pass).
#[test]
fn rollout_fused_in_parts() {
    let parts = GpuOptions {
        max_fused_storage_buffers: Some(16),
        layout: GpuLayout { scene_in_storage: true, ..Default::default() },
        ..Default::default()
    };
    let Some(ctx) = gpu("paper-6 fused in parts") else { return };
    let s = faulty_with("paper-6", 7, 300, |_| {});
    // Nine passes a step, four for the observations, against 8 and 3 fused whole.
    assert_eq!(GpuVecEnv::with_context(ctx, &s, 4, parts).unwrap().passes_per_decision(), 5 * 9 + 4);
    rollout("paper-6", 32, 200, parts, |_| {});
}

/// A decision every step, and episodes that start staggered over whole decisions.
#[test]
fn rollout_paper_4_every_step_and_staggered() {
    rollout("paper-4", 32, 1000, GpuOptions::default(), |c| {
        c.decision_period = 1;
        c.stagger_starts = true;
    });
    rollout("paper-4", 32, 200, GpuOptions::default(), |c| c.stagger_starts = true);
}

/// The scripted demonstrator drives both paths (it reads the whole state every step), so
/// that deliveries and completed collections happen in free running too; collections are
/// small so that several complete before the episodes end.
#[test]
fn rollout_paper_6_demonstrator() {
    demonstrator_rollout("paper-6 demonstrator rollout", "paper-6", |c| c.collection_per_lifter = 1);
}

/// The same on the shared floor with every delivered brick restocked at once.
#[test]
fn rollout_shared_6_demonstrator_restocked_on_delivery() {
    demonstrator_rollout("shared-6 demonstrator rollout, restocked on delivery", "shared-6", |c| {
        c.collection_per_lifter = 1;
        c.restock = lifters::sim::scenario::Restock::OnDelivery;
    });
}

fn demonstrator_rollout(test: &str, name: &str, tweak: fn(&mut ScenarioConfig)) {
    let Some(ctx) = gpu(test) else { return };
    let factories = 8;
    let s = faulty_with(name, 3, 500, tweak);
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    let mut gpu = GpuVecEnv::with_context(ctx, &s, factories, GpuOptions::default()).unwrap();
    let mut demo = lifters::demonstrator::Demonstrator::new(&s, factories);
    let mut actions = vec![0u32; factories * s.lifters()];
    for t in 0..160u32 {
        let c = cpu.world().unwrap().clone();
        let g = gpu.world().unwrap();
        compare(&s, &c, g, Field::ALL, &format!("{test}, step {t}")).unwrap_or_else(|e| panic!("{e}"));
        demo.act(&s, &c, &mut actions);
        cpu.step(lifters::sim::vecenv::Actions::Discrete(&actions)).unwrap();
        gpu.step(lifters::sim::vecenv::Actions::Discrete(&actions)).unwrap();
        check_step(&mut cpu, &mut gpu, &format!("{test}, decision {}", t + 1)).unwrap_or_else(|e| panic!("{e}"));
    }
    let w = cpu.world().unwrap();
    let collections: u32 = w.stats.iter().map(|x| x.collections).sum();
    let episodes: u32 = w.stats.iter().map(|x| x.episodes).sum();
    let delivered: u32 = w.stats.iter().map(|x| x.delivered).sum();
    assert!(collections > 0 && episodes > 0, "{test}: {collections} collections, {episodes} episodes: not exercised");
    eprintln!("{test}: {delivered} deliveries, {collections} collections, {episodes} episode ends");
}

/// The largest size `lifters bench --backend gpu` runs: 65 536 × 6 lifters in two chunks
/// of observations and dispatches folded into two dimensions, from a state reached by
/// random play, compared whole after a few steps. Minutes on lavapipe, so opt-in:
/// `cargo test --release --test kernels -- --ignored`.
#[test]
#[ignore]
fn full_size_paper_6() {
    let test = "paper-6 at 65536 factories";
    let Some(ctx) = gpu(test) else { return };
    let factories = 65_536;
    let s = faulty_with("paper-6", 9, 300, |_| {});
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    for t in 0..30 {
        step_words(&mut cpu, &action_words(&s, factories, t)).unwrap();
    }
    let mut gpu = GpuVecEnv::from_world(ctx, &s, cpu.world().unwrap().clone(), GpuOptions::default()).unwrap();
    eprintln!("{test}: {} chunks", gpu.chunks().len());
    for t in 30..33 {
        let a = action_words(&s, factories, t);
        step_words(&mut cpu, &a).unwrap();
        step_words(&mut gpu, &a).unwrap();
    }
    let c = cpu.world().unwrap().clone();
    compare(&s, &c, gpu.world().unwrap(), Field::ALL, &format!("{test}, step 33")).unwrap_or_else(|e| panic!("{e}"));
}

/// The device-resident step (`lifters bench --resident`): 12 decisions recorded into one
/// submission, in two chunks, with the actions of every decision read from one device
/// buffer, equal the CPU stepped with the same actions one decision at a time; and the
/// timestamp profile names every kernel of a decision with a time.
#[test]
fn resident_decisions_in_one_submission() {
    use lifters::gpu::resident::{ResidentActions, kernel_split};
    use lifters::sim::vecenv::{Actions, random_actions};
    let test = "paper-6 resident";
    let Some(ctx) = gpu(test) else { return };
    let factories = 24;
    let s = faulty_with("paper-6", 5, 300, |_| {});
    let mut cpu = CpuVecEnv::new(&s, factories).unwrap();
    let mut gpu =
        GpuVecEnv::with_context(ctx, &s, factories, GpuOptions { max_chunk_factories: Some(10), ..Default::default() })
            .unwrap();
    let actions = ResidentActions::random(&mut gpu, 5);
    actions.step(&mut gpu, 0, 12).unwrap();
    let mut words = vec![0u32; factories * s.lifters()];
    for t in 0..12u32 {
        random_actions(&s, factories, t % 5, &mut words);
        cpu.step(Actions::Discrete(&words)).unwrap();
    }
    let c = cpu.world().unwrap().clone();
    compare(&s, &c, gpu.world().unwrap(), Field::ALL, &format!("{test}, after 12 decisions"))
        .unwrap_or_else(|e| panic!("{e}"));
    if !gpu.context().device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
        eprintln!("{test}: no timestamp queries on {}; the profile is not checked", gpu.context().describe());
        return;
    }
    let split = kernel_split(&mut gpu, &actions, 2).unwrap();
    let names: Vec<&str> = split.iter().flat_map(|(k, _)| k.split('+')).collect();
    let expected: Vec<&str> = lifters::sim::rules::RULES.iter().map(|r| r.name).collect();
    assert_eq!(names, expected, "{test}: the profile names every kernel once, in step order");
    assert_eq!(gpu.passes_per_decision(), 43, "{test}: passes a decision");
    assert!(split.iter().any(|(k, _)| k == "observe+cast_rays+mask_moves"), "{test}: {split:?}");
    assert!(split.iter().all(|(_, t)| t.is_finite() && *t >= 0.0), "{test}: {split:?}");
    assert!(split.iter().map(|(_, t)| t).sum::<f64>() > 0.0, "{test}: a decision took no GPU time: {split:?}");
}

/// `restart` with another seed (what Python's `reset(seed=…)` calls) equals a new
/// environment of that seed, on both paths, and keeps the observation buffer where it
/// was: the Python API's numpy arrays are views over it. A scenario of other sizes is
/// refused with its name.
#[test]
fn restart_with_another_seed_keeps_the_buffers() {
    let factories = 5;
    let (first, second) = (scenario::load("paper-6", 3).unwrap(), scenario::load("paper-6", 11).unwrap());
    let mut envs: Vec<(&str, Box<dyn VecEnv>)> = vec![("cpu", Box::new(CpuVecEnv::new(&first, factories).unwrap()))];
    if let Some(ctx) = gpu("paper-6 restart") {
        envs.push(("gpu", Box::new(GpuVecEnv::with_context(ctx, &first, factories, Default::default()).unwrap())));
    }
    let mut reference = CpuVecEnv::new(&second, factories).unwrap();
    for t in 0..30 {
        step_words(&mut reference, &action_words(&second, factories, t)).unwrap();
    }
    let expected = reference.world().unwrap().clone();
    for (path, env) in &mut envs {
        let test = format!("paper-6 restart on the {path} path");
        for t in 0..7 {
            step_words(env.as_mut(), &action_words(&first, factories, t)).unwrap();
        }
        let before = env.observations().unwrap().as_ptr();
        env.restart(&second).unwrap();
        for t in 0..30 {
            step_words(env.as_mut(), &action_words(&second, factories, t)).unwrap();
        }
        assert_eq!(env.observations().unwrap().as_ptr(), before, "{test}: the observations moved");
        compare(&second, &expected, env.world().unwrap(), Field::ALL, &format!("{test}, 30 decisions on"))
            .unwrap_or_else(|e| panic!("{e}"));
        let other = scenario::load("paper-4", 11).unwrap();
        let err = format!("{:#}", env.restart(&other).unwrap_err());
        assert!(err.contains("paper-4") && err.contains("sizes differ"), "{test}: {err}");
    }
}

/// More factories than memory holds are refused before anything is allocated (the OOM
/// killer would end the process with no message), the GPU path counting its host mirror
/// and, on a software adapter, the device's copy in host memory too.
#[test]
fn more_factories_than_memory_holds_are_refused() {
    let s = scenario::load("paper-6", 3).unwrap();
    let err = format!("{:#}", CpuVecEnv::new(&s, 1_000_000_000).err().unwrap());
    assert!(err.starts_with("1000000000 factories hold") && !err.contains("twice"), "{err}");
    let Some(ctx) = gpu("paper-6 × 10⁹") else { return };
    let software = ctx.info.device_type == wgpu::DeviceType::Cpu;
    let err = format!("{:#}", GpuVecEnv::with_context(ctx, &s, 1_000_000_000, Default::default()).err().unwrap());
    assert!(err.starts_with("1000000000 factories hold") && err.contains("of memory available"), "{err}");
    assert_eq!(err.contains("twice"), software, "{err}");
}
