//! The scripted demonstrator is the reference that imitation learning copies (docs/architecture.md#the-demonstrator),
//! so these tests hold it to measurable standards on fixed seeds: throughput, collisions,
//! margin over the random policy, steady progress of every lifter, and coping with faults.
//! Run with `--nocapture` to see the measured figures.

use lifters::demonstrator::Demonstrator;
use lifters::sim::consts::*;
use lifters::sim::layout::{EventTotals, Vec2i};
use lifters::sim::rules::assign_owners::owner_of;
use lifters::sim::scenario::*;
use lifters::sim::vecenv::*;

/// The paper's "first five minutes".
const STEPS: u32 = 3000;

/// What one lifter did over a run.
#[derive(Clone, Debug, Default)]
struct LifterRecord {
    drops: u32,
    /// Collisions of any kind.
    collisions: u32,
    /// Longest run of steps with work to do (carrying, or owning a floor brick) and no
    /// delivery; `worst_gap_at` is the step it ended or was measured at.
    worst_gap: u32,
    worst_gap_at: u32,
    /// Longest run of steps with work to do spent within one metre of one spot.
    worst_stall: u32,
    worst_stall_at: u32,
}

struct Record {
    lifters: Vec<LifterRecord>,
    summary: Summary,
}

impl Record {
    fn drops(&self) -> u32 {
        self.lifters.iter().map(|l| l.drops).sum()
    }
    fn per_lifter(&self) -> f64 {
        self.drops() as f64 / self.lifters.len() as f64
    }
    fn collisions(&self) -> u32 {
        self.lifters.iter().map(|l| l.collisions).sum()
    }
}

/// Runs one factory for `steps` simulated steps (whole decisions) under the demonstrator
/// (or the random policy), calling `each` after every decision with its first step.
fn run(s: &Scenario, steps: u32, demonstrator: bool, mut each: impl FnMut(u32, &lifters::sim::state::World)) -> Record {
    let n = s.lifters();
    let period = s.params.decision_period;
    let mut env = CpuVecEnv::new(s, 1).unwrap();
    let mut demo = Demonstrator::new(s, 1);
    let mut a = vec![0u32; n];
    let mut rec = vec![LifterRecord::default(); n];
    let mut gap = vec![0u32; n];
    let mut stall = vec![0u32; n];
    let mut anchor: Vec<Vec2i> = env.world().unwrap().pos.clone();
    let mut before = env.world().unwrap().totals.clone();
    for d in 0..steps / period {
        let t = d * period;
        if demonstrator {
            demo.act(s, env.world().unwrap(), &mut a);
        } else {
            random_actions(s, 1, d, &mut a);
        }
        env.step(Actions::Discrete(&a)).unwrap();
        let w = env.world().unwrap();
        for i in 0..n {
            let r = &mut rec[i];
            let (now, was) = (w.totals[i], before[i]);
            let dropped = now.drops - was.drops;
            let hits = |t: &EventTotals| t.wall + t.obstacle + t.machine + t.truck + t.human + t.lifter;
            r.drops += dropped;
            r.collisions += hits(&now) - hits(&was);
            let owns = w
                .bricks
                .iter()
                .enumerate()
                .any(|(b, x)| x.holder == BRICK_ON_FLOOR && owner_of(&w.owner, b) == i as i32);
            let work = w.health[i].active != 0 && (w.cargo[i] != NONE || owns);
            gap[i] = if dropped != 0 { 0 } else { gap[i] + period * work as u32 };
            if gap[i] > r.worst_gap {
                (r.worst_gap, r.worst_gap_at) = (gap[i], t);
            }
            let p = w.pos[i];
            if !work || (p.x - anchor[i].x).abs() > 100 || (p.y - anchor[i].y).abs() > 100 {
                anchor[i] = p;
                stall[i] = 0;
            } else {
                stall[i] += period;
            }
            if stall[i] > r.worst_stall {
                (r.worst_stall, r.worst_stall_at) = (stall[i], t);
            }
        }
        before.copy_from_slice(&w.totals);
        each(t, w);
    }
    let summary = Summary::of(s, env.world().unwrap());
    Record { lifters: rec, summary }
}

fn scenario(name: &str, seed: u32) -> Scenario {
    load(name, seed).unwrap()
}

fn report(what: &str, r: &Record) {
    let worst_gap = r.lifters.iter().map(|l| l.worst_gap).max().unwrap();
    let worst_stall = r.lifters.iter().map(|l| l.worst_stall).max().unwrap();
    let each: Vec<u32> = r.lifters.iter().map(|l| l.drops).collect();
    println!(
        "{what}: {:.1} bricks/lifter {each:?}, {} collisions, worst gap {worst_gap}, worst stall {worst_stall}, collections {}",
        r.per_lifter(),
        r.collisions(),
        r.summary.collections_completed
    );
}

/// Every lifter with work to do delivers at least every `max_gap` steps and never spends
/// `max_stall` steps within a metre of one spot.
fn assert_steady(what: &str, r: &Record, max_gap: u32, max_stall: u32) {
    for (i, l) in r.lifters.iter().enumerate() {
        assert!(
            l.worst_gap <= max_gap,
            "{what}: lifter {i} went {} steps with work but no delivery (until step {})",
            l.worst_gap,
            l.worst_gap_at
        );
        assert!(
            l.worst_stall <= max_stall,
            "{what}: lifter {i} stalled {} steps within 1 m with work to do (until step {})",
            l.worst_stall,
            l.worst_stall_at
        );
    }
}

fn assert_conserved(what: &str, s: &Summary) {
    assert_eq!(
        s.bricks_on_floor + s.bricks_carried + s.bricks_delivered + s.bricks_retired,
        s.bricks_spawned,
        "{what}: bricks lost or made: {s:?}"
    );
}

#[test]
fn delivers_fifteen_bricks_per_lifter_in_five_minutes_on_the_paper_layouts() {
    for name in ["paper-1", "paper-4", "paper-6"] {
        for seed in [0, 1, 2] {
            let s = scenario(name, seed);
            let what = format!("{name} seed {seed}");
            let r = run(&s, STEPS, true, |_, _| {});
            report(&what, &r);
            for (i, l) in r.lifters.iter().enumerate() {
                assert!(l.drops >= 15, "{what}: lifter {i} delivered {} bricks in {STEPS} steps (want ≥ 15)", l.drops);
            }
            // Collisions are possible only when boxed in with no safe move; allow one per lifter.
            assert!(
                r.collisions() as usize <= s.lifters(),
                "{what}: {} collision steps (want ≤ {})",
                r.collisions(),
                s.lifters()
            );
            assert_conserved(&what, &r.summary);
        }
    }
}

#[test]
fn beats_the_random_policy_by_a_wide_margin() {
    for name in ["paper-1", "paper-4", "paper-6"] {
        let s = scenario(name, 0);
        let demo = run(&s, STEPS, true, |_, _| {});
        let random = run(&s, STEPS, false, |_, _| {});
        report(&format!("{name} demonstrator"), &demo);
        report(&format!("{name} random"), &random);
        assert!(
            demo.per_lifter() >= 10.0 * random.per_lifter().max(1.0),
            "{name}: demonstrator {:.1} bricks/lifter vs random {:.1}: want at least ten times as many",
            demo.per_lifter(),
            random.per_lifter()
        );
        let (dr, rr) = (demo.summary.mean_reward_per_lifter, random.summary.mean_reward_per_lifter);
        assert!(dr >= rr + 10.0, "{name}: mean reward per lifter {dr:.2} (demonstrator) vs {rr:.2} (random)");
        assert!(
            demo.collisions() * 20 <= random.collisions().max(20),
            "{name}: {} collision steps vs random's {}",
            demo.collisions(),
            random.collisions()
        );
    }
}

#[test]
fn every_lifter_makes_steady_progress() {
    for name in ["paper-1", "paper-4", "paper-6"] {
        for seed in [0, 1, 2] {
            let what = format!("{name} seed {seed}");
            let r = run(&scenario(name, seed), STEPS, true, |_, _| {});
            assert_steady(&what, &r, 600, 150);
        }
    }
}

#[test]
fn copes_with_failures_and_loses_no_brick() {
    let clean = scenario("paper-4", 0);
    // Fail lifter 1 while it carries a brick: find a decision that it starts loaded in the
    // fault-free run, which the faulted run repeats exactly up to the fault (at that
    // decision's first step).
    let period = clean.params.decision_period;
    let mut carrying_at = None;
    run(&clean, 1000, true, |t, w| {
        if carrying_at.is_none() && t >= 300 && w.cargo[1] != NONE {
            carrying_at = Some(t + period);
        }
    });
    let t_fail = carrying_at.expect("lifter 1 never carries a brick after step 300");
    let (t_down, t_up) = (t_fail + 300, t_fail + 900);
    let mut cfg = ScenarioConfig::builtin("paper-4", 0).unwrap().unwrap();
    cfg.faults.scheduled = vec![
        // For good: its neighbours must take over its bay.
        ScheduledFaultConfig { lifter: 1, step: t_fail, repair_after: 0 },
        ScheduledFaultConfig { lifter: 3, step: t_down, repair_after: t_up - t_down },
    ];
    let s = Scenario::compile(cfg, 0).unwrap();
    // The whole episode: one collection takes three lifters longer than five minutes.
    let steps = s.params.max_steps - 1;
    let mut dropped: Option<(usize, Vec2i)> = None;
    let mut picked_by = None;
    let mut delivered_at = None;
    // Counters at the fault and at the repair; what happened since is the difference.
    let (mut collections_at_fault, mut collections_now) = (0, 0);
    let (mut drops_at_repair, mut drops_now) = (None, 0);
    let mut lifter_1_at_fault = None;
    let r = run(&s, steps, true, |t, w| {
        assert_conserved(&format!("step {t}"), &Summary::of(&s, w));
        if t == t_fail {
            // The step whose clock started at t_fail applied the fault.
            assert_eq!(w.health[1].active, 0, "step {t}: lifter 1 should have failed");
            let at = w.pos[1];
            let b = w.bricks.iter().position(|b| b.holder == BRICK_ON_FLOOR && b.x == at.x && b.y == at.y);
            dropped = Some((b.expect("the failed lifter's brick must lie on the floor where it stands"), at));
            collections_at_fault = w.stats[0].collections;
            lifter_1_at_fault = Some((w.totals[1].picks, w.totals[1].drops));
        }
        if t > t_fail {
            let now = (w.totals[1].picks, w.totals[1].drops);
            assert_eq!(Some(now), lifter_1_at_fault, "step {t}: failed lifter 1 picked or dropped");
        }
        collections_now = w.stats[0].collections;
        if let Some((b, _)) = dropped {
            let holder = w.bricks[b].holder;
            if picked_by.is_none() && holder >= 0 {
                picked_by = Some((holder, t, w.stats[0].collections));
            }
            // Delivered, or laid out afresh because its collection was completed.
            let completed = picked_by.is_some_and(|(_, _, c)| w.stats[0].collections > c);
            if picked_by.is_some() && delivered_at.is_none() && (holder == BRICK_DELIVERED || completed) {
                delivered_at = Some(t);
            }
        }
        if (t_down..t_up).contains(&t) {
            assert_eq!(w.health[3].active, 0, "step {t}: lifter 3 should be down");
        }
        if t >= t_up && drops_at_repair.is_none() {
            drops_at_repair = Some(w.totals[3].drops);
        }
        drops_now = w.totals[3].drops;
    });
    report(
        &format!("paper-4 seed 0, {steps} steps, lifter 1 fails at step {t_fail}, lifter 3 down {t_down}..{t_up}"),
        &r,
    );
    let (b, at) = dropped.unwrap();
    let (who, when, _) = picked_by.unwrap_or_else(|| {
        panic!("brick {b} dropped at {at:?} by lifter 1 at step {t_fail} was never picked up again")
    });
    let delivered = delivered_at
        .unwrap_or_else(|| panic!("brick {b}, picked up again by lifter {who} at step {when}, was never delivered"));
    println!(
        "brick {b} dropped at step {t_fail}, picked up by lifter {who} at step {when}, delivered by step {delivered}"
    );
    assert_ne!(who, 1, "the failed lifter cannot pick");
    assert!(
        collections_now > collections_at_fault,
        "no collection completed after lifter 1 failed: the others did not clear its bay"
    );
    let drops_after_repair = drops_now - drops_at_repair.expect("the run reaches the repair");
    assert!(drops_after_repair >= 5, "lifter 3 delivered {drops_after_repair} bricks after its repair at step {t_up}");
    let others: u32 = [0, 2, 3].iter().map(|&i| r.lifters[i].drops).sum();
    assert!(others >= 3 * 15 * steps / STEPS, "lifters 0, 2 and 3 delivered {others} bricks in {steps} steps");
    assert_steady("paper-4 with failures", &r, 600, 150);
}

#[test]
fn works_on_the_scalable_and_random_layouts() {
    for (name, seed) in [("factory-16", 0), ("random-6", 0), ("random-6", 2)] {
        let what = format!("{name} seed {seed}");
        let s = scenario(name, seed);
        let r = run(&s, 1500, true, |_, _| {});
        report(&what, &r);
        for (i, l) in r.lifters.iter().enumerate() {
            assert!(l.drops >= 7, "{what}: lifter {i} delivered {} bricks in 1500 steps (want ≥ 7)", l.drops);
        }
        assert!(r.collisions() as usize <= s.lifters(), "{what}: {} collision steps", r.collisions());
        assert_steady(&what, &r, 600, 150);
        assert_conserved(&what, &r.summary);
    }
}
