//! `World::check_consistent`, which both `from_world`s run: every state the rules make
//! passes it, and each hand-made fault it looks for is refused in one line that names the
//! factory, the entity and what is wrong.

use lifters::demonstrator::Demonstrator;
use lifters::sim::consts::*;
use lifters::sim::rules::{self, Phase};
use lifters::sim::scenario::*;
use lifters::sim::state::World;
use lifters::sim::vecenv::*;

/// paper-6 with lifters 1 and 3 failing while the demonstrator works, so that bricks are
/// dropped where lifters fail (`FactoryMut::lay_brick`) and picked up again; with
/// `short`, collections of 6 bricks and episodes of 1000 steps, so that runs of a few
/// hundred decisions replace collections and end episodes.
fn faulted(short: bool) -> Scenario {
    let mut cfg = ScenarioConfig::builtin("paper-6", 3).unwrap().unwrap();
    cfg.faults.scheduled = vec![
        ScheduledFaultConfig { lifter: 1, step: 200, repair_after: 300 },
        ScheduledFaultConfig { lifter: 3, step: 450, repair_after: 0 },
    ];
    if short {
        (cfg.collection_per_lifter, cfg.max_steps) = (1, 1000);
    }
    Scenario::compile(cfg, 3).unwrap()
}

/// Runs `factories` factories under the demonstrator for `decisions` decisions, calling
/// `each` on the world after every one.
fn demonstrate(s: &Scenario, factories: usize, decisions: u32, mut each: impl FnMut(u32, &World)) {
    let mut env = CpuVecEnv::new(s, factories).unwrap();
    let mut demo = Demonstrator::new(s, factories);
    let mut a = vec![0u32; factories * s.lifters()];
    for d in 0..decisions {
        demo.act(s, env.world().unwrap(), &mut a);
        env.step(Actions::Discrete(&a)).unwrap();
        each(d, env.world().unwrap());
    }
}

/// The state between every two rules of every step (where the kernel tests start a
/// kernel) of three factories under the demonstrator, through failures, dropped bricks,
/// replaced collections and episode ends.
#[test]
fn every_state_the_rules_make_is_consistent() {
    let s = faulted(true);
    let (factories, n, bricks) = (3, s.lifters(), s.params.bricks as usize);
    let mut env = CpuVecEnv::new(&s, factories).unwrap();
    let mut demo = Demonstrator::new(&s, factories);
    let mut a = vec![0u32; factories * n];
    let (mut loaded, mut dropped_by_a_fault) = (0, false);
    for d in 0..400 {
        demo.act(&s, env.world().unwrap(), &mut a);
        let w = env.world_mut();
        w.actions.copy_from_slice(&a);
        let steps = (0..s.params.decision_period).flat_map(|_| rules::phase(Phase::Dynamics));
        for (k, rule) in steps.chain(rules::phase(Phase::Observation)).enumerate() {
            w.par_for_each_factory(|mut f| (rule.run)(&s, &mut f));
            w.check_consistent(&s).unwrap_or_else(|e| panic!("decision {d}, rule {k} ({}): {e:#}", rule.name));
        }
        loaded += w.cargo.iter().filter(|&&c| c != NONE).count();
        let at = w.pos[1];
        dropped_by_a_fault |= w.health[1].active == 0
            && w.bricks[..bricks].iter().any(|b| b.holder == BRICK_ON_FLOOR && (b.x, b.y) == (at.x, at.y));
    }
    let w = env.world().unwrap();
    let (collections, episodes) = w.stats.iter().fold((0, 0), |(c, e), x| (c + x.collections, e + x.episodes));
    // Otherwise the cargo, bounds and collection checks were never put to the test.
    assert!(loaded > 300, "only {loaded} lifter-decisions loaded");
    assert!(dropped_by_a_fault, "factory 0's lifter 1 never dropped a brick when it failed");
    let delivered: u32 = w.stats.iter().map(|x| x.delivered).sum();
    eprintln!("{collections} collections, {episodes} episodes, {delivered} delivered, {loaded} loaded");
    assert!(
        collections >= 3 && episodes >= 3,
        "{collections} collections and {episodes} episodes replaced, {delivered} delivered"
    );
}

/// Factory 1 of a demonstrated world at a decision where some lifter of it is loaded, and
/// that lifter.
fn loaded_world(s: &Scenario) -> (World, usize) {
    let mut found = None;
    demonstrate(s, 2, 60, |_, w| {
        let lifters = s.lifters();
        if let Some(i) = (0..lifters).find(|&i| w.cargo[lifters + i] != NONE) {
            found.get_or_insert_with(|| (w.clone(), i));
        }
    });
    found.expect("no lifter of factory 1 loaded in 60 decisions")
}

#[test]
fn a_world_the_rules_could_not_make_is_refused_by_name() {
    let s = faulted(false);
    let (world, i) = loaded_world(&s);
    let (n, bricks) = (s.lifters(), s.params.bricks as usize);
    let cargo = world.cargo[n + i] as usize;
    let floor = (0..bricks).find(|&b| world.bricks[bricks + b].holder == BRICK_ON_FLOOR).expect("a floor brick");
    CpuVecEnv::from_world(&s, world.clone()).expect("the world as the rules made it");
    let refused = |what: &str, change: &dyn Fn(&mut World)| -> String {
        let mut w = world.clone();
        change(&mut w);
        let e = format!("{:#}", CpuVecEnv::from_world(&s, w).err().unwrap_or_else(|| panic!("{what}: accepted")));
        assert!(!e.contains('\n'), "{what}: not one line: {e}");
        e
    };
    let e = refused("cargo names a floor brick", &|w| w.cargo[n + i] = floor as i32);
    assert!(
        e.contains(&format!("factory 1, lifter {i} carries brick {floor}, whose holder is -1, not lifter {i}")),
        "{e}"
    );
    let e = refused("cargo out of range", &|w| w.cargo[n + i] = 10_000);
    assert!(e.contains(&format!("lifter {i} carries brick 10000, but a factory has bricks 0..{bricks}")), "{e}");
    let e = refused("a held brick's lifter carries nothing", &|w| w.cargo[n + i] = NONE);
    assert!(e.contains(&format!("factory 1, brick {cargo} has holder {i}, but lifter {i} carries -1")), "{e}");
    let e = refused("holder out of range", &|w| w.bricks[bricks + floor].holder = 99);
    assert!(e.contains(&format!("brick {floor} has holder 99, which is neither a lifter (0..{n})")), "{e}");
    let e = refused("a floor brick outside its group's bounds", &|w| w.bricks[bricks + floor].x = -1);
    assert!(
        e.contains(&format!("factory 1, brick {floor} lies on the floor at (-1, ")) && e.contains("lay_brick"),
        "{e}"
    );
    let delivered = (0..bricks).filter(|&b| world.bricks[bricks + b].holder == BRICK_DELIVERED).count();
    let e = refused("a collection counted as more delivered than it is", &|w| {
        w.clock[1].collection_delivered = delivered as u32 + 1
    });
    assert!(
        e.contains(&format!(
            "factory 1 counts {} bricks of its collection of {bricks} delivered, and {delivered} are",
            delivered + 1
        )),
        "{e}"
    );
    let route = s.routes[0].count;
    let e = refused("a human past its route", &|w| w.walk[s.params.humans as usize].target = route);
    assert!(
        e.contains(&format!("factory 1, human 0 walks to waypoint {route} of a route of {route} waypoints")),
        "{e}"
    );
    let other = load("paper-4", 0).unwrap();
    let e = format!("{:#}", CpuVecEnv::from_world(&other, world.clone()).err().expect("paper-6's world as paper-4's"));
    assert!(e.contains("sizes do not match"), "{e}");
}
