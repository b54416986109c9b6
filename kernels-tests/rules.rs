//! Each rule's kernel against its CPU twin — one test per rule, named after it (`cargo
//! test --test kernels advance_clock`) — from seeded random states: a CPU environment
//! played for a while under random actions with faults on, then perturbed into rare
//! situations (see `support::perturb`). The rules run in step order on the CPU; before
//! each one the GPU gets the same state, with the rule's outputs overwritten by a
//! sentinel, runs the rule's kernel alone, and its whole world must equal the CPU's after
//! the twin. `fused_passes` runs each pass that fuses several kernels the same way,
//! against their twins run one after another.

use crate::support::*;
use lifters::gpu::kernels::{ArraySizes, KERNELS};
use lifters::gpu::{GpuLayout, GpuOptions, GpuVecEnv};
use lifters::sim::rules::{Data, RULES, rule};
use lifters::sim::scenario::{ActionKind, Scenario, ScenarioConfig};
use lifters::sim::state::{Field, World};
use lifters::sim::vecenv::{CpuVecEnv, VecEnv};
use std::sync::OnceLock;

/// A scenario the rules are checked on, and how its factories are laid out on the GPU.
struct Case {
    name: &'static str,
    factories: usize,
    /// At most this many factories per chunk.
    chunk: Option<usize>,
    /// At most this many workgroups per dispatch dimension (folded dispatches).
    groups: Option<u32>,
    tweak: fn(&mut ScenarioConfig),
}

static CASES: &[Case] = &[
    // Three chunks, and dispatches folded into two dimensions (at most 2 × n groups).
    Case { name: "paper-6", factories: 96, chunk: Some(40), groups: Some(2), tweak: |_| {} },
    // The other branches of the rules: continuous actions (with rounding ties), partitions
    // off (so two lifters can reach for one brick), fewer slots and rays...
    Case {
        name: "paper-4",
        factories: 64,
        chunk: None,
        groups: None,
        tweak: |c| {
            c.partitions = false;
            c.actions.kind = ActionKind::Continuous;
            c.observations.neighbour_slots = 2;
            c.observations.rays = 12;
        },
    },
    // ... a "stay" action, no neighbour slots at all.
    Case {
        name: "paper-6",
        factories: 48,
        chunk: None,
        groups: None,
        tweak: |c| {
            c.partitions = false;
            c.actions.stay = true;
            c.observations.neighbour_slots = 0;
            c.observations.rays = 5;
        },
    },
    // One lifter and one ray (the ray-range wrap's smallest case). 12 bricks a factory,
    // so a subgroup of lavapipe's eight lanes spans two factories, and 37 × 12 = 444 bricks
    // end inside a workgroup.
    Case {
        name: "paper-1",
        factories: 37,
        chunk: None,
        groups: None,
        tweak: |c| {
            c.observations.rays = 1;
        },
    },
    Case { name: "factory-64", factories: 6, chunk: None, groups: None, tweak: |_| {} },
    Case { name: "random-6", factories: 48, chunk: None, groups: None, tweak: |_| {} },
    // The shared floor; on one of its sizes per-step collision penalties and bricks
    // restocked on delivery.
    Case { name: "shared-6", factories: 64, chunk: None, groups: None, tweak: |_| {} },
    Case {
        name: "shared-16",
        factories: 8,
        chunk: None,
        groups: None,
        tweak: |c| {
            c.collision_penalty = lifters::sim::scenario::CollisionPenalty::PerStep;
            c.restock = lifters::sim::scenario::Restock::OnDelivery;
        },
    },
];

/// One random state of one case, and the CPU's state after each rule of the next step:
/// `states[k]` is what rule `k` starts from, `states[k + 1]` what its twin leaves.
struct Prepared {
    case: &'static Case,
    s: Scenario,
    label: String,
    states: Vec<World>,
}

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

/// Every case's three states, computed once and shared by the rules' tests.
fn prepared() -> &'static [Prepared] {
    static PREPARED: OnceLock<Vec<Prepared>> = OnceLock::new();
    PREPARED.get_or_init(|| {
        let mut all = vec![];
        for case in CASES {
            for (round, steps) in [30u32, 160, 290].into_iter().enumerate() {
                let s = faulty_with(case.name, 11 + round as u32, 300, case.tweak);
                let mut w =
                    random_state(&s, case.factories, steps, 5 + 17 * round as u32, (round * case.factories) as u32);
                let mut states = vec![w.clone()];
                for r in RULES {
                    w.par_for_each_factory(|mut f| (r.run)(&s, &mut f));
                    states.push(w.clone());
                }
                let label = format!("{}, state after {steps} random steps (perturbed)", case.name);
                all.push(Prepared { case, s, label, states });
            }
        }
        all
    })
}

/// Words of the state that differ between two worlds.
fn count_changes(a: &World, b: &World) -> usize {
    Field::ALL.iter().map(|&f| a.bytes(f).chunks(4).zip(b.bytes(f).chunks(4)).filter(|(p, q)| p != q).count()).sum()
}

/// Runs rule `name`'s kernel on every prepared state and compares it with the twin.
fn check_rule(name: &str) {
    check_rule_with(name, GpuLayout::default());
}

/// `cast_rays` with a thread per ray (`GpuLayout::ray_threads`), on the same states:
/// blocks of 16 lifters (4 per factory of factory-64), of 6 (paper-6), and of one ray.
#[test]
fn cast_rays_with_a_thread_per_ray() {
    check_rule_with("cast_rays", GpuLayout { ray_threads: true, ..Default::default() });
}

/// The rules whose loads a subgroup's lanes share, with every lane loading every object
/// itself (`GpuLayout::plain_loads`), as a device without subgroups runs them; by default
/// (`rules::assign_owners`, `rules::choose_picks`, …) lavapipe's subgroups share the loads.
#[test]
fn shared_load_rules_with_plain_loads() {
    let shared = ArraySizes { subgroup_loads: true, ..ArraySizes::MAX };
    let sharing: Vec<&str> = KERNELS.iter().filter(|k| k.shares_loads(&shared)).map(|k| k.name).collect();
    assert_eq!(sharing, ["advance_humans", "choose_picks", "assign_owners"], "the rules that share loads");
    for name in sharing {
        check_rule_with(name, GpuLayout { plain_loads: true, ..Default::default() });
    }
}

/// The rules that read a scenario array, with every array in a storage buffer
/// (`GpuLayout::scene_in_storage`), as on a device without room for them in uniform
/// buffers; by default lavapipe binds them all as uniform buffers of their words.
#[test]
fn scene_rules_with_the_scene_in_storage() {
    let reading = RULES.iter().filter(|r| r.spec.bindings.iter().any(|b| matches!(b.data, Data::Scene(_))));
    let names: Vec<&str> = reading.map(|r| r.name).collect();
    assert!(names.len() >= 8 && names.contains(&"resolve_moves"), "{names:?}");
    for name in names {
        check_rule_with(name, GpuLayout { scene_in_storage: true, ..Default::default() });
    }
}

/// [`check_rule`] with the kernels compiled and laid out as `layout` asks.
fn check_rule_with(name: &str, layout: GpuLayout) {
    let made: String = layout.choices().map(|c| format!(" with {}", c.says)).collect();
    let test = format!("kernel {name}{made} vs its CPU twin");
    let Some(ctx) = gpu(&test) else { return };
    let k = RULES.iter().position(|r| r.name == name).expect("a rule");
    let r = rule(name).expect("a rule");
    let mut changed = vec![0usize; CASES.len()];
    for p in prepared() {
        let mut start = p.states[k].clone();
        fill_outputs(&p.s, &mut start, r);
        let opts = GpuOptions {
            max_chunk_factories: p.case.chunk,
            max_workgroups_per_dimension: p.case.groups,
            layout,
            ..Default::default()
        };
        let mut env = GpuVecEnv::from_world(ctx.clone(), &p.s, start, opts).unwrap();
        env.run_kernels(&[name], false).unwrap();
        let want = &p.states[k + 1];
        if let Err(e) = compare(&p.s, want, env.world().unwrap(), Field::ALL, &format!("{}, {test}", p.label)) {
            panic!("{e}");
        }
        let case = CASES.iter().position(|c| std::ptr::eq(c, p.case)).expect("a case");
        changed[case] += count_changes(&p.states[k], want);
    }
    // The rule must have had something to do in these states.
    for (case, &c) in CASES.iter().zip(&changed) {
        let s = faulty_with(case.name, 11, 300, case.tweak);
        let idle =
            (name == "advance_machines" && s.machines.is_empty()) || (name == "advance_humans" && s.routes.is_empty());
        assert!(c > 0 || idle, "the random states of {} never exercised {name}", case.name);
    }
}

/// Every pass that a decision fuses from several kernels (`gpu::kernels::plan_passes`),
/// on every prepared state, against the twins of its rules run one after another: fused,
/// a thread runs every body for its own entity, and no thread may see what another
/// thread's earlier body wrote or has yet to read. Sentinels fill what the pass's rules
/// overwrite, except what an earlier rule of the pass reads.
#[test]
fn fused_passes() {
    let test = "fused passes vs their rules' CPU twins in turn";
    let Some(ctx) = gpu(test) else { return };
    let mut checked = std::collections::BTreeMap::<String, usize>::new();
    for p in prepared() {
        let opts = GpuOptions {
            max_chunk_factories: p.case.chunk,
            max_workgroups_per_dimension: p.case.groups,
            ..Default::default()
        };
        let env = GpuVecEnv::from_world(ctx.clone(), &p.s, p.states[0].clone(), opts).unwrap();
        let fused: std::collections::BTreeSet<String> =
            env.pass_names().into_iter().filter(|n| n.contains('+')).collect();
        for pass in fused {
            let names: Vec<&str> = pass.split('+').collect();
            let first = RULES.iter().position(|r| r.name == names[0]).expect("a rule");
            let rules: Vec<_> = names.iter().map(|n| rule(n).expect("a rule")).collect();
            assert!(rules.iter().zip(&RULES[first..]).all(|(a, b)| a.name == b.name), "{pass}: not consecutive rules");
            let mut start = p.states[first].clone();
            for (k, r) in rules.iter().enumerate() {
                fill_outputs_not_read_by(&p.s, &mut start, r, &rules[..k]);
            }
            let mut env = GpuVecEnv::from_world(ctx.clone(), &p.s, start, opts).unwrap();
            assert_eq!(
                env.run_kernels(&names, true).unwrap(),
                std::slice::from_ref(&pass),
                "{}: run as one pass",
                p.label
            );
            let want = &p.states[first + names.len()];
            if let Err(e) = compare(&p.s, want, env.world().unwrap(), Field::ALL, &format!("{}, pass {pass}", p.label))
            {
                panic!("{e}");
            }
            *checked.entry(pass).or_default() += count_changes(&p.states[first], want);
        }
    }
    let passes: Vec<&str> = checked.keys().map(String::as_str).collect();
    // The factory pass binds 21 storage buffers; a device with fewer splits it.
    if ctx.device.limits().max_storage_buffers_per_shader_stage >= 21 {
        assert_eq!(
            passes,
            ["apply_faults+advance_clock+reset_factories", "observe+cast_rays+mask_moves", "resolve_picks+drop_bricks"]
        );
    }
    assert!(checked.values().all(|&c| c > 0), "a fused pass had nothing to do: {checked:?}");
}

macro_rules! rule_tests {
    ($($name:ident),*) => {
        $(
            #[test]
            fn $name() {
                check_rule(stringify!($name));
            }
        )*
    };
}
lifters::with_rules!(rule_tests);
