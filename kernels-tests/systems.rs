//! Each kernel against its CPU twin, from seeded random states: a CPU environment played
//! for a while under random actions with faults on, then perturbed into rare situations
//! (see `support::perturb`). The systems run in step order on the CPU; before each one,
//! the GPU gets the same state — with the kernel's outputs overwritten by a sentinel —
//! runs the kernel alone, and its whole world must equal the CPU's after the twin.

use crate::support::*;
use lifters::gpu::kernels::WORLD;
use lifters::gpu::{GpuOptions, GpuVecEnv};
use lifters::scenario::{Scenario, ScenarioConfig};
use lifters::systems;
use lifters::vecenv::{CpuVecEnv, VecEnv};
use lifters::world::{FactoryMut, World};

type System = fn(&Scenario, &mut FactoryMut<'_>);

/// (CPU system, the kernels that implement it).
const TWINS: &[(&str, System, &[&str])] = &[
    ("advance_machines", systems::advance_machines, &["advance_machines"]),
    ("advance_humans", systems::advance_humans, &["advance_humans"]),
    ("propose_moves", systems::propose_moves, &["propose_moves"]),
    ("resolve_moves", systems::resolve_moves, &["resolve_moves"]),
    ("commit_moves", systems::commit_moves, &["commit_moves"]),
    ("choose_picks", systems::choose_picks, &["choose_picks"]),
    ("resolve_picks", systems::resolve_picks, &["resolve_picks"]),
    ("drop_bricks", systems::drop_bricks, &["drop_bricks"]),
    ("apply_faults", systems::apply_faults, &["apply_faults"]),
    // The CPU's advance_clock resets finished factories itself; on the GPU that is
    // reset_factories' work, one thread per entity.
    ("advance_clock", systems::advance_clock, &["advance_clock", "reset_factories"]),
    ("assign_owners", systems::assign_owners, &["assign_owners"]),
    ("assign_partitions", systems::assign_partitions, &["assign_partitions"]),
    ("observe", systems::observe, &["observe"]),
    ("cast_rays", systems::cast_rays, &["cast_rays"]),
];

/// A state after `steps` random steps, perturbed, with the next step's actions in place.
fn random_state(s: &Scenario, factories: usize, steps: u32, seed: u32, situation: u32) -> World {
    let mut env = CpuVecEnv::new(s, factories).unwrap();
    for t in 0..steps {
        step_words(&mut env, &action_words(s, factories, t + seed)).unwrap();
    }
    let mut w = env.world().unwrap().clone();
    perturb(s, &mut w, seed ^ steps, situation);
    w.actions.copy_from_slice(&action_words(s, factories, steps + seed));
    w
}

/// Runs every system from `world`, comparing each kernel with its twin; returns what
/// each system changed, so the caller can see that the states were not trivial.
fn check_all(s: &Scenario, world: World, opts: GpuOptions, label: &str) -> Vec<usize> {
    let ctx = gpu(label).expect("checked by the caller");
    let mut cpu = world;
    let mut changed = vec![];
    for &(name, system, kernels) in TWINS {
        let mut start = cpu.clone();
        fill_outputs(s, &mut start, kernels);
        let mut env = GpuVecEnv::from_world(ctx.clone(), s, start, opts).unwrap();
        env.run_kernels(kernels).unwrap();
        let got = env.world().unwrap();
        let before = cpu.clone();
        cpu.par_for_each_factory(|mut w| system(s, &mut w));
        if let Err(e) = compare(s, &cpu, got, &WORLD, &format!("{label}, kernel {name}")) {
            panic!("{e}");
        }
        changed.push(count_changes(&before, &cpu));
    }
    changed
}

fn count_changes(a: &World, b: &World) -> usize {
    WORLD
        .iter()
        .map(|&f| {
            let (x, y) = (lifters::gpu::kernels::world_bytes(a, f).unwrap(), lifters::gpu::kernels::world_bytes(b, f).unwrap());
            x.chunks(4).zip(y.chunks(4)).filter(|(p, q)| p != q).count()
        })
        .sum()
}

fn check_scenario(name: &str, factories: usize, chunk: Option<usize>, groups: Option<u32>, tweak: fn(&mut ScenarioConfig)) {
    let test = format!("kernels vs CPU twins on {name}");
    if gpu(&test).is_none() {
        return;
    }
    let opts = GpuOptions { max_chunk_factories: chunk, max_workgroups_per_dimension: groups };
    let mut totals = vec![0usize; TWINS.len()];
    for (round, steps) in [30u32, 160, 290].into_iter().enumerate() {
        let s = faulty_with(name, 11 + round as u32, 300, tweak);
        let w = random_state(&s, factories, steps, 5 + 17 * round as u32, (round * factories) as u32);
        let changed = check_all(&s, w, opts, &format!("{name}, state after {steps} random steps (perturbed)"));
        totals.iter_mut().zip(changed).for_each(|(t, c)| *t += c);
    }
    // Every system must have had something to do in these states.
    let s = faulty_with(name, 11, 300, tweak);
    for ((name, _, _), &c) in TWINS.iter().zip(&totals) {
        let idle = (*name == "advance_machines" && s.machines.is_empty()) || (*name == "advance_humans" && s.routes.is_empty());
        assert!(c > 0 || idle, "the random states never exercised {name}");
    }
}

#[test]
fn kernels_match_cpu_on_paper_6() {
    // Three chunks, and dispatches folded into two dimensions (at most 2 × n groups).
    check_scenario("paper-6", 96, Some(40), Some(2), |_| {});
}

/// The other branches of the rules: continuous actions (with rounding ties), a "stay"
/// action, partitions off (so two lifters can reach for one brick), fewer slots and rays.
#[test]
fn kernels_match_cpu_on_paper_4_variants() {
    check_scenario("paper-4", 64, None, None, |c| {
        c.partitions = false;
        c.actions.kind = lifters::scenario::ActionKind::Continuous;
        c.observations.neighbour_slots = 2;
        c.observations.rays = 12;
    });
    check_scenario("paper-6", 48, None, None, |c| {
        c.partitions = false;
        c.actions.stay = true;
        c.observations.neighbour_slots = 0;
        c.observations.rays = 5;
    });
}

#[test]
fn kernels_match_cpu_on_factory_64() {
    check_scenario("factory-64", 6, None, None, |_| {});
}

#[test]
fn kernels_match_cpu_on_random_6() {
    check_scenario("random-6", 48, None, None, |_| {});
}
