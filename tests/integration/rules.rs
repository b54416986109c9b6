//! The factory's rules (docs/architecture.md#the-step) on the CPU path, proven on tiny hand-built
//! factories with known outcomes, plus a property test of brick conservation and of
//! "nothing ever overlaps" over long random runs with random faults.
//!
//! The tiny factory: a 40 m × 40 m floor, one truck at the bottom (body x 1500..2500,
//! y 100..500; drop zone y 500..800), spawn points along y = 2000, stock in the top-right
//! corner, no jitter. Tests place lifters, bricks and movers by writing into the world,
//! then step with chosen actions.

use lifters::sim::consts::*;
use lifters::sim::geometry::machine_box;
use lifters::sim::geometry::{circle_overlaps_box, circle_overlaps_rect, circles_overlap, dist2};
use lifters::sim::layout::*;
use lifters::sim::rules;
use lifters::sim::rules::assign_owners::{nearest_active, owner_of};
use lifters::sim::rules::commit_moves::collision_reward;
use lifters::sim::scenario::*;
use lifters::sim::state::World;
use lifters::sim::vecenv::*;
use proptest::prelude::*;

const R: i32 = 75; // lifter radius
const HR: i32 = 40; // human radius
const REACH: i32 = 175; // radius + pick reach
const FLOOR: f32 = 4000.0 * 4000.0;
const STAY: u32 = ACTION_STAY;
const UP: u32 = ACTION_FORWARD;
const DOWN: u32 = ACTION_BACKWARD;
const LEFT: u32 = ACTION_LEFT;
const RIGHT: u32 = ACTION_RIGHT;

/// A decision every step, so that each `Factory::step` below is one step of the rules.
fn tiny(lifters: usize) -> ScenarioConfig {
    ScenarioConfig {
        name: "tiny".into(),
        decision_period: 1,
        floor: Floor { width: 4000, height: 4000 },
        collection_per_lifter: 2,
        lifter: LifterConfig { spawn_jitter: 0, ..LifterConfig::default() },
        human: HumanConfig { pause_probability: 0.0, ..HumanConfig::default() },
        actions: ActionConfig { stay: true, ..ActionConfig::default() },
        spawns: (0..lifters).map(|i| [500 + 500 * i as i32, 2000]).collect(),
        stock: (0..16).map(|k| [3500 - 60 * (k % 8), 3700 - 60 * (k / 8)]).collect(),
        trucks: vec![TruckConfig { min: [1500, 100], max: [2500, 500], loading_edge: Edge::North, zone_depth: 300 }],
        ..ScenarioConfig::default()
    }
}

/// `tiny(2)` plus one of every collidable thing: an obstacle, a heavy machine, a moving
/// machine on a lane at y 1200..1350 and a human walking y = 3300.
fn furnished(rewards: Rewards) -> ScenarioConfig {
    ScenarioConfig {
        rewards,
        boxes: vec![
            BoxConfig { min: [600, 2600], max: [1000, 3000], kind: BoxKind::Obstacle },
            BoxConfig { min: [1400, 2600], max: [1800, 3000], kind: BoxKind::HeavyMachine },
        ],
        machines: vec![MachineConfig { size: [300, 150], from: [600, 1200], to: [3000, 1200], speed: 10 }],
        humans: vec![HumanRouteConfig { route: vec![[600, 3300], [3000, 3300]] }],
        ..tiny(2)
    }
}

/// One factory of a compiled scenario, driven by hand.
struct Factory {
    env: CpuVecEnv,
    s: Scenario,
}

impl Factory {
    fn new(cfg: ScenarioConfig) -> Self {
        let s = Scenario::compile(cfg, 7).unwrap_or_else(|e| panic!("test scenario: {e}"));
        let p = &s.params;
        let sizes = (p.lifter_radius, p.human_radius, p.lifter_radius + p.pick_reach, p.lifter_speed, p.human_speed);
        assert_eq!(sizes, (R, HR, REACH, 30, 12), "these tests assume the default sizes and speeds");
        Factory { env: CpuVecEnv::new(&s, 1).unwrap(), s }
    }
    fn w(&mut self) -> &mut World {
        self.env.world_mut()
    }
    fn put(&mut self, i: usize, x: i32, y: i32) {
        self.w().pos[i] = Vec2i { x, y };
    }
    fn brick(&mut self, b: usize, x: i32, y: i32) {
        self.w().with_factory(0, |mut w| w.lay_brick(b, Vec2i { x, y }));
    }
    /// Lifter i carries brick b, as if it had picked it.
    fn load(&mut self, i: usize, b: usize) {
        let w = self.w();
        w.cargo[i] = b as i32;
        w.bricks[b].holder = i as i32;
    }
    fn step(&mut self, actions: &[u32]) {
        self.env.step(Actions::Discrete(actions)).unwrap();
    }
    fn summary(&mut self) -> Summary {
        let s = self.s.clone();
        Summary::of(&s, self.w())
    }
}

fn at(x: i32, y: i32) -> Vec2i {
    Vec2i { x, y }
}

// ---------------------------------------------------------------------------------------
// Collisions and their rewards (docs/architecture.md#moves-and-collisions)

#[derive(Clone, Copy, Debug, PartialEq)]
enum Hit {
    Wall,
    Obstacle,
    HeavyMachine,
    Truck,
    Human,
    Machine,
    Lifter,
}
const ALL_HITS: [Hit; 7] =
    [Hit::Wall, Hit::Obstacle, Hit::HeavyMachine, Hit::Truck, Hit::Human, Hit::Machine, Hit::Lifter];

struct Crash {
    mask: u32,
    reward: f32,
    totals: EventTotals,
    before: Vec2i,
    after: Vec2i,
    vel: Vec2i,
    other_reward: f32,
    other_mask: u32,
    summary: Summary,
}

/// Lifter 0 drives into one kind of thing; lifter 1 stands still (in the lifter case it is
/// what lifter 0 drives into, elsewhere it is out of the way).
fn crash(rewards: Rewards, hit: Hit) -> Crash {
    let mut f = Factory::new(furnished(rewards));
    {
        let w = f.w();
        w.human_pos[0] = at(2000, 3300);
        w.walk[0] = Walk { target: 1, pause: 100, waited: 0 };
        // Machine box x 1100..1400, moving +x: 1110..1410 after this step's advance.
        w.shuttle[0] = Shuttle { offset: 500, dir: 1, waited: 0 };
    }
    f.put(1, 3000, 2000);
    let (start, action) = match hit {
        Hit::Wall => (at(90, 1500), LEFT),
        Hit::Obstacle => (at(800, 2515), UP),
        Hit::HeavyMachine => (at(1600, 2515), UP),
        Hit::Truck => (at(2000, 585), DOWN),
        Hit::Human => (at(2000 - R - HR - 20, 3300), RIGHT),
        Hit::Machine => (at(1250, 1350 + R + 20), DOWN),
        Hit::Lifter => {
            f.put(1, 2160, 1600);
            (at(2000, 1600), RIGHT)
        }
    };
    f.put(0, start.x, start.y);
    f.step(&[action, STAY]);
    let summary = f.summary();
    let w = f.w();
    Crash {
        mask: w.events[0].collisions,
        reward: w.reward[0],
        totals: w.totals[0],
        before: start,
        after: w.pos[0],
        vel: w.vel[0],
        other_reward: w.reward[1],
        other_mask: w.events[1].collisions,
        summary,
    }
}

fn expected_bit(hit: Hit) -> u32 {
    match hit {
        Hit::Wall => HIT_WALL,
        // Heavy machinery is a static box: the machine bit is for moving machines.
        Hit::Obstacle | Hit::HeavyMachine => HIT_OBSTACLE,
        Hit::Truck => HIT_TRUCK,
        Hit::Human => HIT_HUMAN,
        Hit::Machine => HIT_MACHINE,
        Hit::Lifter => HIT_LIFTER,
    }
}

fn counter(t: &EventTotals, bit: u32) -> u32 {
    match bit {
        HIT_WALL => t.wall,
        HIT_OBSTACLE => t.obstacle,
        HIT_MACHINE => t.machine,
        HIT_TRUCK => t.truck,
        HIT_HUMAN => t.human,
        HIT_LIFTER => t.lifter,
        _ => unreachable!(),
    }
}

#[test]
fn every_collision_is_rejected_and_costs_its_table_reward() {
    for hit in ALL_HITS {
        let c = crash(Rewards::default(), hit);
        let bit = expected_bit(hit);
        assert_eq!(c.mask, bit, "{hit:?}: events.collisions {:#x}, expected {bit:#x}", c.mask);
        assert_eq!(c.reward, -0.1, "{hit:?}: reward (docs/architecture.md#rewards says -0.1)");
        assert_eq!(c.after, c.before, "{hit:?}: a rejected lifter must stay put");
        assert_eq!(c.vel, Vec2i::default(), "{hit:?}: a rejected lifter has zero velocity");
        for other in [HIT_WALL, HIT_OBSTACLE, HIT_MACHINE, HIT_TRUCK, HIT_HUMAN, HIT_LIFTER] {
            let want = (other == bit) as u32;
            assert_eq!(counter(&c.totals, other), want, "{hit:?}: totals counter for bit {other:#x}");
        }
        assert_eq!((c.totals.picks, c.totals.drops), (0, 0), "{hit:?}: no pick or drop");
        // The bystander did nothing, so it neither collides nor pays.
        assert_eq!((c.other_mask, c.other_reward), (0, 0.0), "{hit:?}: lifter 1 (standing still)");
        // The summary recomputes rewards from the counters alone.
        let mean = (c.reward + c.other_reward) as f64 / 2.0;
        assert!(
            (c.summary.mean_reward_per_lifter - mean).abs() < 1e-6,
            "{hit:?}: summary mean reward {} vs {mean}",
            c.summary.mean_reward_per_lifter
        );
    }
}

#[test]
fn each_collision_reward_comes_from_its_own_field() {
    let r = Rewards {
        wall: -0.11,
        lifter: -0.12,
        human: -0.13,
        truck: -0.14,
        obstacle: -0.15,
        pick: 0.31,
        drop: 0.52,
        collection: 1.7,
    };
    for hit in ALL_HITS {
        let c = crash(r.clone(), hit);
        let want = match hit {
            Hit::Wall => r.wall,
            Hit::Obstacle | Hit::HeavyMachine | Hit::Machine => r.obstacle, // "obstacle or machine"
            Hit::Truck => r.truck,
            Hit::Human => r.human,
            Hit::Lifter => r.lifter,
        };
        assert_eq!(c.reward, want, "{hit:?}: reward");
    }
}

#[test]
fn touching_is_not_colliding() {
    // Exact integer geometry: a circle exactly touching a wall, box, human or lifter is free.
    let mut f = Factory::new(furnished(Rewards::default()));
    f.w().human_pos[0] = at(2000, 3300);
    f.w().walk[0] = Walk { target: 1, pause: 100, waited: 0 };
    f.w().shuttle[0] = Shuttle { offset: 0, dir: -1, waited: 0 };
    let cases = [
        ("wall", at(R + 30, 1500), LEFT, at(R, 1500)),
        ("obstacle", at(800, 2600 - R - 30), UP, at(800, 2600 - R)),
        ("human", at(2000 - R - HR - 30, 3300), RIGHT, at(2000 - R - HR, 3300)),
        ("lifter", at(2000, 1600), RIGHT, at(2030, 1600)),
    ];
    for (what, start, action, end) in cases {
        f.put(0, start.x, start.y);
        f.put(1, 2030 + 2 * R, 1600);
        f.step(&[action, STAY]);
        let w = f.w();
        assert_eq!(w.events[0].collisions, 0, "{what}: touching reported as collision");
        assert_eq!(w.pos[0], end, "{what}: position");
        assert_eq!(w.reward[0], 0.0, "{what}: reward");
    }
}

#[test]
fn a_lifter_may_not_enter_where_another_lifter_was() {
    let mut f = Factory::new(tiny(2));
    // Lifter 0 moves into lifter 1's old circle while lifter 1 moves away: rejected.
    f.put(0, 1000, 1500);
    f.put(1, 1000 + 2 * R + 20, 1500);
    f.step(&[RIGHT, RIGHT]);
    let w = f.w();
    assert_eq!(w.events[0].collisions, HIT_LIFTER, "lifter 0 entered lifter 1's old position");
    assert_eq!(w.pos[0], at(1000, 1500), "lifter 0 position");
    assert_eq!(w.reward[0], -0.1, "lifter 0 reward");
    assert_eq!(w.events[1].collisions, 0, "lifter 1 moved away freely");
    assert_eq!(w.pos[1], at(1000 + 2 * R + 50, 1500), "lifter 1 position");
    assert_eq!(w.reward[1], 0.0, "lifter 1 reward");
}

#[test]
fn two_lifters_proposing_overlapping_positions_are_both_rejected() {
    // Old positions are 184 apart and each proposal clears the other's old circle (164);
    // only the two proposals overlap (141 < 150).
    let a = at(1000, 1500);
    let b = at(1130, 1630);
    let mut f = Factory::new(tiny(2));
    f.put(0, a.x, a.y);
    f.put(1, b.x, b.y);
    f.step(&[RIGHT, DOWN]);
    {
        let w = f.w();
        for i in 0..2 {
            assert_eq!(w.events[i].collisions, HIT_LIFTER, "lifter {i}: events.collisions");
            assert_eq!(w.reward[i], -0.1, "lifter {i}: reward");
            assert_eq!(w.totals[i].lifter, 1, "lifter {i}: totals.lifter");
        }
        assert_eq!((w.pos[0], w.pos[1]), (a, b), "both must stay put");
    }
    // Control: the same move alone is accepted, so the rejection came from the proposals.
    f.step(&[RIGHT, STAY]);
    let w = f.w();
    assert_eq!(w.events[0].collisions, 0, "lifter 0 alone");
    assert_eq!(w.pos[0], at(1030, 1500), "lifter 0 alone moved");
}

// ---------------------------------------------------------------------------------------
// Movers yield (docs/architecture.md#movers)

#[test]
fn humans_wait_for_lifters_and_never_overlap_them() {
    // Patient beyond the test's length: giving way has a test of its own.
    let mut f = Factory::new(ScenarioConfig { yield_patience: 1000, ..furnished(Rewards::default()) });
    f.w().human_pos[0] = at(1500, 3300);
    f.w().walk[0] = Walk { target: 1, pause: 0, waited: 0 };
    f.w().shuttle[0] = Shuttle { offset: 0, dir: -1, waited: 0 };
    f.put(0, 1800, 3300);
    for t in 0..40 {
        f.step(&[STAY, STAY]);
        let w = f.w();
        let (h, l) = (w.human_pos[0], w.pos[0]);
        assert!(!circles_overlap(h, l, R + HR), "step {t}: human at {h:?} overlaps lifter 0 at {l:?}");
        assert_eq!(w.events[0].collisions, 0, "step {t}: a standing lifter never collides with a human walking at it");
    }
    // 12 cm a step from x = 1500: 1680 is the last stop before touching (1692 would overlap).
    assert_eq!(f.w().human_pos[0], at(1680, 3300), "the human must wait just short of the lifter");
    // Once the lifter leaves, the human walks on.
    for _ in 0..10 {
        f.step(&[DOWN, STAY]);
    }
    for _ in 0..5 {
        f.step(&[STAY, STAY]);
    }
    let h = f.w().human_pos[0];
    assert!(h.x > 1680, "the human must resume walking, still at {h:?}");
}

#[test]
fn moving_machines_wait_for_lifters_and_never_overlap_them() {
    // Patient beyond the test's length: giving way has a test of its own.
    let mut f = Factory::new(ScenarioConfig { yield_patience: 1000, ..furnished(Rewards::default()) });
    f.w().walk[0] = Walk { target: 1, pause: 1000, waited: 0 };
    // Machine box x 1100..1400, y 1200..1350, moving +x; lifter 25 cm ahead of it in the lane.
    f.w().shuttle[0] = Shuttle { offset: 500, dir: 1, waited: 0 };
    f.put(0, 1400 + R + 25, 1275);
    let path = f.s.machines[0];
    for t in 0..30 {
        f.step(&[STAY, STAY]);
        let w = f.w();
        let (x0, y0, x1, y1) = machine_box(&path, w.shuttle[0].offset);
        let l = w.pos[0];
        assert!(
            !circle_overlaps_rect(l.x, l.y, R, x0, y0, x1, y1),
            "step {t}: machine {x0}..{x1} overlaps lifter 0 at {l:?}"
        );
        assert_eq!(
            w.events[0].collisions, 0,
            "step {t}: a standing lifter never collides with a machine driving at it"
        );
    }
    // 10 cm a step: offset 520 leaves 5 cm, 530 would overlap.
    assert_eq!(f.w().shuttle[0].offset, 520, "the machine must stop just short of the lifter");
    for _ in 0..8 {
        f.step(&[UP, STAY]);
    }
    assert!(f.w().shuttle[0].offset > 520, "the machine must move on once the lifter has left its lane");
}

#[test]
fn a_human_or_machine_kept_waiting_gives_way() {
    let patience = 20;
    let mut f = Factory::new(ScenarioConfig { yield_patience: patience, ..furnished(Rewards::default()) });
    // The human of `humans_wait_…` and, in the machine's lane, the machine of
    // `moving_machines_wait_…`: both stop short of a lifter that stands in their way.
    f.w().human_pos[0] = at(1500, 3300);
    f.w().walk[0] = Walk { target: 1, pause: 0, waited: 0 };
    f.put(0, 1800, 3300);
    f.w().shuttle[0] = Shuttle { offset: 500, dir: 1, waited: 0 };
    f.put(1, 1400 + R + 25, 1275);
    let mut human_waited = 0;
    let mut machine_waited = 0;
    for t in 0..3 * patience {
        let (h0, m0) = (f.w().human_pos[0], f.w().shuttle[0].offset);
        f.step(&[STAY, STAY]);
        let w = f.w();
        human_waited = if w.human_pos[0] == h0 { human_waited + 1 } else { 0 };
        machine_waited = if w.shuttle[0].offset == m0 { machine_waited + 1 } else { 0 };
        assert!(human_waited <= patience, "step {t}: the human has waited {human_waited} steps");
        assert!(machine_waited <= patience, "step {t}: the machine has waited {machine_waited} steps");
    }
    // The human turned back towards its first waypoint (x 600), the machine reversed.
    let w = f.w();
    assert!(w.human_pos[0].x < 1680 - 12 * patience as i32 / 2, "the human went back: {:?}", w.human_pos[0]);
    assert_eq!(w.walk[0].target, 0, "the human heads for the waypoint it came from");
    assert!(w.shuttle[0].dir == -1 && w.shuttle[0].offset < 500, "the machine reversed: {:?}", w.shuttle[0]);
    assert_eq!(w.totals[0].human + w.totals[1].machine, 0, "giving way touches no one");
}

// ---------------------------------------------------------------------------------------
// Decisions: actions held for `decision_period` steps (docs/architecture.md#decisions)

/// A paper-4 factory with faults and short episodes, at decision period `period`.
#[test]
fn the_moves_into_something_within_the_decision_are_masked() {
    // `furnished`: the obstacle spans x 600..1000, y 2600..3000; a human walks y = 3300,
    // a moving machine a lane at y 1200..1350. Lifters are placed from where those stand.
    type Places<'a> = &'a dyn Fn(&Scenario, &World) -> [(i32, i32); 2];
    let mask_of = |period: u32, places: Places| {
        let mut f = Factory::new(ScenarioConfig { decision_period: period, ..furnished(Rewards::default()) });
        let s = f.s.clone();
        for (i, (x, y)) in places(&s, f.w()).into_iter().enumerate() {
            f.put(i, x, y);
        }
        f.w().with_factory(0, |mut w| rules::observe_factory(&s, &mut w));
        f.w().unsafe_moves.clone()
    };
    let bit = |a: u32| 1u32 << a;
    // 100 cm below the obstacle: five steps of 30 cm reach it, one does not. 20 cm from
    // the left wall: even one step crosses it.
    let below_box_and_by_the_wall = |_: &Scenario, _: &World| [(800, 2600 - R - 100), (R + 20, 2000)];
    assert_eq!(mask_of(5, &below_box_and_by_the_wall), vec![bit(UP), bit(LEFT)]);
    assert_eq!(mask_of(1, &below_box_and_by_the_wall), vec![0, bit(LEFT)]);
    // 100 cm above the human, and 50 cm above the moving machine, where they are now.
    let above_human_and_machine = |s: &Scenario, w: &World| {
        let h = w.human_pos[0];
        let (x0, _, _, y1) = machine_box(&s.machines[0], w.shuttle[0].offset);
        [(h.x, h.y + R + HR + 100), (x0 + 100, y1 + R + 50)]
    };
    assert_eq!(mask_of(5, &above_human_and_machine), vec![bit(DOWN), bit(DOWN)]);
    assert_eq!(mask_of(1, &above_human_and_machine), vec![0, 0]);
    // Out in the open nothing is masked.
    assert_eq!(mask_of(5, &|_: &Scenario, _: &World| [(2000, 2200), (3000, 2200)]), vec![0, 0]);
}

fn held(period: u32) -> Scenario {
    let mut cfg = busy_paper_4();
    cfg.decision_period = period;
    Scenario::compile(cfg, 5).unwrap()
}

#[test]
fn a_decision_is_its_steps_with_the_action_held_and_their_rewards_summed() {
    let (five, one) = (held(5), held(1));
    let (factories, decisions) = (3, 160);
    let mut by_decision = CpuVecEnv::new(&five, factories).unwrap();
    let mut by_step = CpuVecEnv::new(&one, factories).unwrap();
    let mut a = vec![0u32; factories * five.lifters()];
    let mut episodes = 0;
    for d in 0..decisions {
        random_actions(&five, factories, d, &mut a);
        by_decision.step(Actions::Discrete(&a)).unwrap();
        // Five single steps with the same actions, their rewards summed in order.
        let mut sum = vec![0f32; a.len()];
        for k in 0..5 {
            by_step.step(Actions::Discrete(&a)).unwrap();
            for (s, &r) in sum.iter_mut().zip(by_step.rewards().unwrap()) {
                *s = if k == 0 { r } else { *s + r };
            }
        }
        let (x, y) = (by_decision.world().unwrap().clone(), by_step.world().unwrap().clone());
        let bits = |v: &[f32]| v.iter().map(|r| r.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.decision_reward), bits(&sum), "decision {d}: the decision's reward is its steps' sum");
        // Everything else is the same state, observations included, but the unsafe moves,
        // which look one decision ahead: five steps in one run, one in the other.
        let same_but_reward =
            World { decision_reward: y.decision_reward.clone(), unsafe_moves: y.unsafe_moves.clone(), ..x.clone() };
        assert!(same_but_reward == y, "decision {d}: the states differ");
        assert_eq!(by_decision.dones().unwrap(), by_step.dones().unwrap(), "decision {d}: episode ends");
        episodes = x.stats.iter().map(|s| s.episodes).sum::<u32>();
    }
    assert!(episodes >= 3 * factories as u32, "the runs must cross episode resets: {episodes}");
}

#[test]
fn staggered_starts_spread_the_first_episodes_over_whole_decisions() {
    let mut cfg = busy_paper_4();
    cfg.decision_period = 5;
    cfg.stagger_starts = true;
    let s = Scenario::compile(cfg, 3).unwrap();
    let env = CpuVecEnv::new(&s, 64).unwrap();
    let w = env.world_ref();
    let starts: Vec<u32> = w.clock.iter().map(|c| c.step).collect();
    assert!(starts.iter().all(|&t| t % 5 == 0 && t < s.params.max_steps), "{starts:?}");
    let distinct: std::collections::BTreeSet<u32> = starts.iter().copied().collect();
    assert!(distinct.len() > 20, "64 factories start at only {} different steps: {starts:?}", distinct.len());
    // Off, every factory starts at step 0.
    let plain = CpuVecEnv::new(&held(5), 8).unwrap();
    assert!(plain.world_ref().clock.iter().all(|c| c.step == 0));
}

// ---------------------------------------------------------------------------------------
// Picks, drops and collections (docs/architecture.md#picks-drops-and-collections)

#[test]
fn an_empty_lifter_picks_a_brick_within_reach_once() {
    let mut f = Factory::new(tiny(1));
    f.put(0, 1000, 2500);
    f.brick(0, 1000 + REACH + 1, 2500); // just out of reach
    f.brick(1, 1000, 3000);
    f.step(&[STAY]);
    assert_eq!(f.w().cargo[0], NONE, "a brick at reach + 1 cm must not be picked");
    assert_eq!(f.w().reward[0], 0.0, "no reward without a pick");

    f.brick(0, 1000 + REACH, 2500); // exactly at reach
    f.brick(1, 1000, 2500 + REACH);
    f.step(&[STAY]);
    {
        let w = f.w();
        assert_eq!(w.cargo[0], 0, "the lowest-index brick within reach is picked");
        assert_eq!(w.bricks[0].holder, 0, "brick 0 holder");
        assert_eq!(w.events[0].picked, 1, "events.picked");
        assert_eq!(w.reward[0], 0.3, "pick reward (docs/architecture.md#rewards)");
        assert_eq!(w.totals[0].picks, 1, "totals.picks");
    }
    // Capacity one: brick 1, also within reach, stays on the floor.
    f.step(&[STAY]);
    let w = f.w();
    assert_eq!((w.cargo[0], w.bricks[1].holder), (0, BRICK_ON_FLOOR), "a loaded lifter picks nothing more");
    assert_eq!(
        (w.events[0].picked, w.reward[0], w.totals[0].picks),
        (0, 0.0, 1),
        "second step: no pick event or reward"
    );
}

#[test]
fn a_loaded_lifter_drops_its_brick_in_the_drop_zone() {
    let mut f = Factory::new(tiny(1));
    f.put(0, 2000, 830); // 30 cm north of the zone's top edge (y = 800)
    f.load(0, 0);
    f.step(&[UP]);
    assert_eq!(f.w().cargo[0], 0, "outside the zone the brick stays on the forks");
    f.step(&[DOWN]);
    f.step(&[DOWN]);
    let w = f.w();
    assert_eq!(w.pos[0], at(2000, 800), "lifter on the zone's edge");
    assert_eq!(w.cargo[0], NONE, "cargo after the drop");
    assert_eq!(w.bricks[0].holder, BRICK_DELIVERED, "brick 0 holder");
    assert_eq!(w.events[0].dropped, 1, "events.dropped");
    assert_eq!(w.reward[0], 0.5, "drop reward (docs/architecture.md#rewards)");
    assert_eq!(w.totals[0].drops, 1, "totals.drops");
    assert_eq!(w.stats[0].delivered, 1, "stats.delivered");
    assert_eq!(w.clock[0].collection_delivered, 1, "clock.collection_delivered");
    assert_eq!(w.events[0].bonus, 0, "one brick of two is not the whole collection");
}

/// Restocked on delivery, a delivered brick lies again where it was picked up, counts as
/// spawned, and a collection's worth of deliveries pays the bonus without a new layout.
#[test]
fn restocked_on_delivery_a_brick_goes_back_where_it_was_picked() {
    let mut cfg = tiny(1);
    cfg.restock = Restock::OnDelivery;
    let mut f = Factory::new(cfg);
    let picked_at = [0, 1].map(|b| (f.w().bricks[b].x, f.w().bricks[b].y));
    f.put(0, 2000, 830);
    let mut bonuses = vec![];
    for b in [0, 1] {
        f.load(0, b);
        f.step(&[DOWN]);
        let w = f.w();
        assert_eq!((w.cargo[0], w.events[0].dropped), (NONE, 1), "brick {b} delivered");
        assert_eq!(
            (w.bricks[b].holder, w.bricks[b].x, w.bricks[b].y),
            (BRICK_ON_FLOOR, picked_at[b].0, picked_at[b].1)
        );
        bonuses.push(w.events[0].bonus);
        f.step(&[UP]);
    }
    assert_eq!(bonuses, [0, 1], "the second delivery completes a collection of two");
    let w = f.w();
    assert_eq!(
        (w.stats[0].delivered, w.stats[0].spawned, w.stats[0].collections),
        (2, 4, 1),
        "delivered, spawned, collections"
    );
    assert!(w.bricks.iter().all(|b| b.holder == BRICK_ON_FLOOR), "every brick is on the floor again");
    let sum = f.summary();
    assert_eq!(sum.bricks_lost(), 0, "{sum:?}");
}

#[test]
fn the_whole_collection_pays_every_lifter_and_a_new_one_appears() {
    let mut cfg = tiny(2);
    cfg.collection_per_lifter = 1; // two bricks
    let mut f = Factory::new(cfg);
    f.put(0, 2000, 830);
    f.put(1, 1700, 830);
    f.load(0, 0);
    f.load(1, 1);
    f.step(&[UP, DOWN]);
    {
        let w = f.w();
        assert_eq!((w.events[1].dropped, w.events[1].bonus), (1, 0), "lifter 1 drops the first brick, no bonus yet");
        assert_eq!(w.reward[1], 0.5, "lifter 1 reward for the first brick");
    }
    f.step(&[DOWN, UP]);
    f.step(&[DOWN, STAY]);
    let spawned_before = 2;
    let stock = f.s.stock.clone();
    let w = f.w();
    assert_eq!(w.events[0].dropped, 1, "lifter 0 drops the last brick");
    assert_eq!(w.reward[0], 0.5 + 1.0, "lifter 0: drop + collection bonus");
    assert_eq!(w.reward[1], 1.0, "lifter 1 gets the collection bonus without doing anything this step");
    for i in 0..2 {
        assert_eq!(w.events[i].bonus, 1, "lifter {i}: events.bonus");
    }
    assert_eq!(w.stats[0].collections, 1, "stats.collections");
    assert_eq!(w.stats[0].spawned, spawned_before + 2, "stats.spawned counts the new collection");
    assert_eq!(w.clock[0].collection_delivered, 0, "the collection counter restarts");
    for (b, brick) in w.bricks.iter().enumerate() {
        assert_eq!(brick.holder, BRICK_ON_FLOOR, "brick {b} of the new collection lies on the floor");
        assert!(stock.contains(&at(brick.x, brick.y)), "brick {b} at {:?}, not a stock slot", (brick.x, brick.y));
    }
}

// ---------------------------------------------------------------------------------------
// Ownership (docs/architecture.md#partitions-and-ownership)

#[test]
fn only_the_nearest_active_lifter_may_pick() {
    for partitions in [true, false] {
        let mut cfg = tiny(2);
        cfg.partitions = partitions;
        let mut f = Factory::new(cfg);
        // Both lifters reach brick 0; lifter 1 is nearer to it. Brick 1 is nearer to
        // lifter 0 and only it reaches it.
        f.put(0, 1000, 2500);
        f.put(1, 1300, 2500);
        f.brick(0, 1000 + 170, 2500);
        f.brick(1, 1000 - 100, 2500);
        f.step(&[STAY, STAY]);
        let w = f.w();
        if partitions {
            assert_eq!((w.cargo[0], w.cargo[1]), (1, 0), "partitions on: each lifter picks the brick it owns");
        } else {
            // Anyone within reach may pick: lifter 0 takes the lowest-index brick it reaches.
            assert_eq!(
                (w.cargo[0], w.cargo[1]),
                (0, NONE),
                "partitions off: lifter 0 takes brick 0, lifter 1 loses it"
            );
        }
    }
}

#[test]
fn a_failed_lifter_owns_nothing() {
    let mut f = Factory::new(tiny(2));
    f.put(0, 1000, 2500);
    f.put(1, 1300, 2500);
    f.w().health[1] = Health { active: 0, repair_at: 0 };
    f.brick(0, 1000 + 170, 2500); // nearer to the failed lifter 1
    f.step(&[STAY, STAY]);
    let w = f.w();
    assert_eq!(w.cargo[0], 0, "with its nearer neighbour failed, lifter 0 owns and picks brick 0");
    assert_eq!(w.cargo[1], NONE, "a failed lifter picks nothing");
}

#[test]
fn equal_distance_goes_to_the_lower_index() {
    for swap in [false, true] {
        let mut f = Factory::new(tiny(2));
        let (x0, x1) = if swap { (1340, 1000) } else { (1000, 1340) };
        f.put(0, x0, 2500);
        f.put(1, x1, 2500);
        f.brick(0, 1170, 2500); // 170 from both
        f.brick(1, 1170, 3500); // out of reach, equidistant
        f.step(&[STAY, STAY]);
        let w = f.w();
        assert_eq!((w.cargo[0], w.cargo[1]), (0, NONE), "swap {swap}: the tie goes to lifter 0");
        assert_eq!(owner_of(&w.owner, 1), 0, "swap {swap}: owner of the equidistant floor brick");
        assert_eq!(
            owner_of(&w.owner, 1),
            nearest_active(&w.pos, &w.health, at(1170, 3500)),
            "owner table vs nearest_active"
        );
    }
}

#[test]
fn two_lifters_choosing_one_brick_the_lower_index_wins() {
    let mut cfg = tiny(2);
    cfg.partitions = false;
    let mut f = Factory::new(cfg);
    f.put(1, 1000, 2500);
    f.put(0, 1250, 2500);
    f.brick(0, 1100, 2500); // nearer to lifter 1, within both reaches
    f.brick(1, 1100, 2600); // within lifter 1's reach only
    f.step(&[STAY, STAY]);
    {
        let w = f.w();
        assert_eq!(w.cargo[0], 0, "lifter 0 (lower index) wins brick 0");
        assert_eq!(w.cargo[1], NONE, "lifter 1 chose brick 0 too and gets nothing this step");
        assert_eq!((w.reward[0], w.reward[1]), (0.3, 0.0), "rewards");
    }
    f.step(&[STAY, STAY]);
    assert_eq!(f.w().cargo[1], 1, "next step lifter 1 picks the brick left");
}

// ---------------------------------------------------------------------------------------
// Faults (docs/architecture.md#faults)

fn conserved(f: &mut Factory, when: &str) {
    let s = f.summary();
    assert_eq!(
        s.bricks_on_floor + s.bricks_carried + s.bricks_delivered,
        s.bricks_spawned - s.bricks_retired,
        "{when}: on floor {} + carried {} + delivered {} != spawned {} - retired {}",
        s.bricks_on_floor,
        s.bricks_carried,
        s.bricks_delivered,
        s.bricks_spawned,
        s.bricks_retired
    );
}

fn area_close(got: f32, want: f32, what: &str) {
    assert!((got - want).abs() <= want * 1e-4, "{what}: cell area {got}, expected {want}");
}

#[test]
fn a_failure_drops_the_brick_grows_the_neighbours_and_a_neighbour_picks_it_up() {
    let mut cfg = tiny(3);
    cfg.faults.scheduled = vec![ScheduledFaultConfig { lifter: 1, step: 3, repair_after: 0 }];
    let mut f = Factory::new(cfg);
    for (i, x) in [1000, 2000, 3000].into_iter().enumerate() {
        f.put(i, x, 2500);
    }
    f.load(1, 0);
    for t in 0..3 {
        f.step(&[STAY, STAY, STAY]);
        assert_eq!(f.w().health[1].active, 1, "step {t}: lifter 1 fails only at episode step 3");
    }
    {
        let w = f.w();
        area_close(w.cells[0].area, 1500.0 * 4000.0, "lifter 0 before");
        area_close(w.cells[1].area, 1000.0 * 4000.0, "lifter 1 before");
        assert_eq!(w.neighbours[..4], [1, NONE, NONE, NONE], "lifter 0's neighbours before");
    }
    // Lifter 1 still moves in the step it fails in: faults come after moves.
    f.step(&[STAY, RIGHT, STAY]);
    let dropped_at = at(2030, 2500);
    {
        let w = f.w();
        assert_eq!(w.health[1].active, 0, "lifter 1 failed");
        assert_eq!(w.pos[1], dropped_at, "lifter 1 moved this step, then failed");
        assert_eq!(w.cargo[1], NONE, "a failed lifter carries nothing");
        assert_eq!(
            w.bricks[0],
            Brick { x: dropped_at.x, y: dropped_at.y, holder: BRICK_ON_FLOOR },
            "its brick fell where it stands"
        );
        assert_eq!(w.cells[1].area, 0.0, "a failed lifter has no cell");
        area_close(w.cells[0].area, 2000.0 * 4000.0, "lifter 0 after");
        area_close(w.cells[2].area, 2000.0 * 4000.0, "lifter 2 after");
        area_close(w.cells[0].area + w.cells[2].area, FLOOR, "the two active cells tile the floor");
        assert_eq!(
            w.neighbours[..4],
            [2, NONE, NONE, NONE],
            "lifter 0's neighbours after: lifter 2, across the vanished cell"
        );
        assert_eq!(w.neighbours[4..8], [NONE; 4], "a failed lifter has no neighbours");
        assert_eq!(
            owner_of(&w.owner, 0),
            2,
            "the dropped brick belongs to the nearest active lifter (2 at 970 cm, 0 at 1030 cm)"
        );
    }
    conserved(&mut f, "after the failure");
    // Lifter 2 walks to the brick lying under the failed lifter: in reach (175) at 160 cm,
    // after 27 steps, without touching the failed lifter (150).
    for k in 1..=27 {
        f.step(&[STAY, RIGHT, LEFT]);
        let w = f.w();
        assert_eq!(w.pos[1], dropped_at, "step {k}: a failed lifter does not move");
        assert_eq!(w.events[2].collisions, 0, "step {k}: lifter 2 collided");
        let want = if k < 27 { NONE } else { 0 };
        assert_eq!(w.cargo[2], want, "step {k}: lifter 2 at {:?}, cargo", w.pos[2]);
    }
    conserved(&mut f, "after the pick");
    // The failed lifter is an obstacle: one step closer collides.
    f.step(&[STAY, STAY, LEFT]);
    assert_eq!(f.w().events[2].collisions, HIT_LIFTER, "a failed lifter still blocks");
}

#[test]
fn a_scheduled_fault_is_repaired_after_repair_after_steps() {
    let mut cfg = tiny(1);
    cfg.faults.scheduled = vec![ScheduledFaultConfig { lifter: 0, step: 2, repair_after: 5 }];
    let mut f = Factory::new(cfg);
    f.put(0, 1000, 2500);
    // After call k the clock reads k. The fault fires in the call that starts at step 2,
    // after that call's move; the repair in the call that starts at step 2 + 5, before
    // the next call's move.
    let active = [1, 1, 0, 0, 0, 0, 0, 1, 1, 1];
    let x = [1030, 1060, 1090, 1090, 1090, 1090, 1090, 1090, 1120, 1150];
    for k in 0..10 {
        f.step(&[RIGHT]);
        let w = f.w();
        assert_eq!(w.health[0].active, active[k], "after step {}: active", k + 1);
        assert_eq!(w.pos[0].x, x[k], "after step {}: x", k + 1);
        assert_eq!(w.events[0].collisions, 0, "after step {}: a failed lifter does not collide", k + 1);
    }
}

#[test]
fn random_faults_follow_the_rate_and_the_repair_time() {
    let run = |rate: f64, repair: u32| -> Vec<u32> {
        let mut cfg = tiny(2);
        cfg.faults.rate = rate;
        cfg.faults.repair_steps = repair;
        let mut f = Factory::new(cfg);
        (0..12)
            .map(|_| {
                f.step(&[STAY, STAY]);
                f.w().health[0].active + 10 * f.w().health[1].active
            })
            .collect()
    };
    assert_eq!(run(0.0, 3), vec![11; 12], "rate 0: nobody fails");
    // Rate 1: each lifter fails at once, is repaired 3 steps later and fails again in the
    // following step.
    let cycle: Vec<u32> = (1..=12).map(|k| if k % 4 == 0 { 11 } else { 0 }).collect();
    assert_eq!(run(1.0, 3), cycle, "rate 1, repair 3");
    assert_eq!(run(1.0, 0), vec![0; 12], "rate 1, no repair");
}

// ---------------------------------------------------------------------------------------
// Episodes (docs/architecture.md#clock-and-episodes)

#[test]
fn an_episode_ends_after_max_steps_and_the_factory_resets_in_place() {
    let mut cfg = tiny(2);
    cfg.max_steps = 10;
    cfg.faults.scheduled = vec![ScheduledFaultConfig { lifter: 1, step: 5, repair_after: 0 }];
    let mut f = Factory::new(cfg);
    let bricks = f.w().bricks.len() as u32;
    f.put(0, 2000, 830);
    f.load(0, 0);
    f.step(&[DOWN, STAY]);
    assert_eq!(f.w().events[0].dropped, 1, "setup: lifter 0 delivers one brick");
    for t in 2..10 {
        f.step(&[UP, RIGHT]);
        assert_eq!(f.env.dones().unwrap(), vec![0], "step {t}: not done yet");
    }
    assert_eq!(f.w().health[1].active, 0, "setup: lifter 1 failed at step 5");
    f.step(&[UP, RIGHT]);
    assert_eq!(f.env.dones().unwrap(), vec![1], "step 10 ends the episode");
    let spawns = f.s.spawns.clone();
    let stock = f.s.stock.clone();
    let w = f.w();
    assert_eq!(w.clock[0], Clock { step: 0, episode: 1, collection_delivered: 0, done: 1 }, "clock after the reset");
    assert_eq!(w.stats[0].episodes, 1, "stats.episodes");
    assert_eq!(w.stats[0].retired, bricks - 1, "stats.retired: every brick not delivered");
    assert_eq!(w.stats[0].spawned, 2 * bricks, "stats.spawned: a fresh collection");
    assert_eq!(w.stats[0].delivered, 1, "stats.delivered survives the reset");
    assert_eq!(w.totals[0].drops, 1, "totals survive the reset");
    for (i, &spawn) in spawns.iter().enumerate().take(2) {
        assert_eq!(w.pos[i], spawn, "lifter {i} back at its spawn (no jitter)");
        assert_eq!(w.cargo[i], NONE, "lifter {i} cargo");
        assert_eq!(w.health[i].active, 1, "lifter {i} is active again");
        let o = &w.obs[i * w.dims.obs..(i + 1) * w.dims.obs];
        let want = [spawn.x as f32 / 4000.0, spawn.y as f32 / 4000.0, 0.0, 0.0, 0.0, 1.0];
        assert_eq!(o[..6], want, "lifter {i}: observation (x, y, vx, vy, carrying, active) of the new episode");
    }
    for (b, brick) in w.bricks.iter().enumerate() {
        assert_eq!(brick.holder, BRICK_ON_FLOOR, "brick {b} holder");
        assert!(stock.contains(&at(brick.x, brick.y)), "brick {b} not on a stock slot");
        let owner = nearest_active(&w.pos, &w.health, at(brick.x, brick.y));
        assert_eq!(owner_of(&w.owner, b), owner, "brick {b}: owner recomputed for the new episode");
    }
    f.step(&[UP, RIGHT]);
    assert_eq!(f.env.dones().unwrap(), vec![0], "the next step is not done");
    assert_eq!(f.w().clock[0].step, 1, "the new episode's clock runs");
}

#[test]
fn resets_jitter_spawns_within_bounds_and_differently_per_episode() {
    let mut cfg = tiny(3);
    cfg.max_steps = 3;
    cfg.lifter.spawn_jitter = 100;
    let mut f = Factory::new(cfg);
    let spawns = f.s.spawns.clone();
    let mut starts = vec![];
    for episode in 0..4 {
        let w = f.w();
        assert_eq!(w.clock[0].episode, episode, "episode counter");
        for (i, s) in spawns.iter().enumerate() {
            let p = w.pos[i];
            assert!(
                (p.x - s.x).abs() <= 100 && (p.y - s.y).abs() <= 100,
                "episode {episode}, lifter {i}: {p:?} is not within 100 cm of spawn {s:?}"
            );
        }
        starts.push(w.pos.clone());
        for _ in 0..3 {
            f.step(&[STAY; 3]);
        }
    }
    for e in 1..starts.len() {
        assert_ne!(starts[e], starts[e - 1], "episodes {} and {e} start from the same jittered positions", e - 1);
    }
}

// ---------------------------------------------------------------------------------------
// Reproducibility

/// A decision every step, episodes of 250 steps, faults on.
fn busy_paper_4() -> ScenarioConfig {
    let mut cfg = ScenarioConfig::builtin("paper-4", 0).unwrap().unwrap();
    cfg.decision_period = 1;
    cfg.max_steps = 250;
    cfg.faults.rate = 0.002;
    cfg.faults.repair_steps = 120;
    cfg
}

fn random_run(s: &Scenario, factories: usize, steps: u32) -> World {
    let mut env = CpuVecEnv::new(s, factories).unwrap();
    let mut a = vec![0u32; factories * s.lifters()];
    for t in 0..steps {
        random_actions(s, factories, t, &mut a);
        env.step(Actions::Discrete(&a)).unwrap();
    }
    env.world().unwrap().clone()
}

#[test]
fn the_same_seed_gives_the_same_state_and_another_seed_another() {
    let s = Scenario::compile(busy_paper_4(), 11).unwrap();
    let a = random_run(&s, 3, 600);
    let b = random_run(&s, 3, 600);
    assert!(a == b, "two runs from seed 11 differ");
    assert!(a.stats.iter().all(|x| x.episodes == 2), "the runs must cross episode resets: {:?}", a.stats);
    let c = random_run(&s.with_seed(12), 3, 600);
    assert_ne!(a.pos, c.pos, "seeds 11 and 12 give the same lifter positions");
    assert_ne!(a.human_pos, c.human_pos, "seeds 11 and 12 give the same human positions");
    // Factories are independent: factory 0 of three evolves as a factory alone.
    let alone = random_run(&s, 1, 600);
    let n = s.lifters();
    assert_eq!(alone.pos[..], a.pos[..n], "factory 0 depends on the number of factories");
    assert_eq!(
        alone.bricks[..],
        a.bricks[..alone.bricks.len()],
        "factory 0's bricks depend on the number of factories"
    );
    assert_eq!(alone.stats[0], a.stats[0], "factory 0's stats depend on the number of factories");
    assert_ne!(a.pos[..n], a.pos[n..2 * n], "factories 0 and 1 behave identically");
}

// ---------------------------------------------------------------------------------------
// Actions (docs/architecture.md#actions)

#[test]
fn continuous_actions_are_quantised_to_whole_cm_half_to_even_and_clamped() {
    let mut cfg = tiny(1);
    cfg.actions = ActionConfig { kind: ActionKind::Continuous, stay: false };
    let mut f = Factory::new(cfg);
    // Speed 30: 0.75 → 22.5 → 22 and 0.25 → 7.5 → 8 (ties to even, not away from zero).
    let cases: [([f32; 2], [i32; 2]); 7] = [
        ([0.75, -0.25], [22, -8]),
        ([0.25, -0.75], [8, -22]),
        ([-0.75, 0.75], [-22, 22]),
        ([0.5, 1.0], [15, 30]),
        ([2.5, -40.0], [30, -30]),
        ([0.01, -0.01], [0, 0]),
        ([0.1, 0.9], [3, 27]),
    ];
    for (a, d) in cases {
        f.put(0, 2000, 2500);
        f.env.step(Actions::Continuous(&a)).unwrap();
        let w = f.w();
        assert_eq!(w.pos[0], at(2000 + d[0], 2500 + d[1]), "action {a:?}: displacement");
        assert_eq!(w.vel[0], at(d[0], d[1]), "action {a:?}: velocity");
        assert_eq!(w.events[0].collisions, 0, "action {a:?}: no collision");
        assert_eq!([f32::from_bits(w.actions[0]), f32::from_bits(w.actions[1])], a, "action {a:?}: stored as f32 bits");
    }
    let e = f.env.step(Actions::Discrete(&[0])).unwrap_err().to_string();
    assert!(e.contains("continuous"), "discrete actions on a continuous scenario: {e}");
}

fn err_of(env: &mut CpuVecEnv, a: Actions<'_>) -> String {
    let before = env.world().unwrap().clone();
    let e = env.step(a).expect_err("an invalid action must be refused").to_string();
    assert!(*env.world().unwrap() == before, "a refused step changed the state ({e})");
    e
}

#[test]
fn invalid_actions_are_refused_with_a_clear_message() {
    let mut cfg = tiny(2);
    cfg.actions.stay = false;
    let s = Scenario::compile(cfg, 1).unwrap();
    let mut env = CpuVecEnv::new(&s, 2).unwrap();
    let e = err_of(&mut env, Actions::Discrete(&[0, 1, 2]));
    assert!(e.contains("expected 4 actions") && e.contains("got 3"), "wrong count: {e}");
    let e = err_of(&mut env, Actions::Discrete(&[0, 1, 2, 4]));
    assert!(e.contains("lifter 3") && e.contains("action 4") && e.contains("4 discrete"), "out of range: {e}");
    let e = err_of(&mut env, Actions::Discrete(&[u32::MAX, 0, 0, 0]));
    assert!(e.contains("lifter 0"), "u32::MAX: {e}");
    let e = err_of(&mut env, Actions::Continuous(&[0.0; 8]));
    assert!(e.contains("discrete"), "continuous actions on a discrete scenario: {e}");
    env.step(Actions::Discrete(&[0, 1, 2, 3])).expect("valid actions still work after refusals");

    let mut cfg = tiny(2);
    cfg.actions.stay = true;
    let mut env = CpuVecEnv::new(&Scenario::compile(cfg, 1).unwrap(), 1).unwrap();
    env.step(Actions::Discrete(&[4, 4])).expect("stay is action 4 when enabled");
    let e = err_of(&mut env, Actions::Discrete(&[5, 4]));
    assert!(e.contains("lifter 0") && e.contains("5 discrete"), "out of range with stay: {e}");

    let mut cfg = tiny(2);
    cfg.actions = ActionConfig { kind: ActionKind::Continuous, stay: false };
    let mut env = CpuVecEnv::new(&Scenario::compile(cfg, 1).unwrap(), 1).unwrap();
    let e = err_of(&mut env, Actions::Continuous(&[0.0, 0.5, f32::NAN, 0.0]));
    assert!(e.contains("value 2") && e.contains("NaN") && e.contains("finite"), "NaN: {e}");
    let e = err_of(&mut env, Actions::Continuous(&[0.0, f32::INFINITY, 0.0, 0.0]));
    assert!(e.contains("value 1") && e.contains("finite"), "infinity: {e}");
    let e = err_of(&mut env, Actions::Continuous(&[0.0, 0.5, 0.0]));
    assert!(e.contains("expected 4") && e.contains("got 3"), "odd count: {e}");
}

// ---------------------------------------------------------------------------------------
// Conservation and no-overlap, over long random runs

/// Every invariant of one world after a step, or what broke it (factory, lifter, field).
/// The invariants are listed one after another in one function (~110 lines) so that the
/// whole list reads as a checklist.
#[allow(clippy::too_many_lines)] // a checklist of invariants, read top to bottom
fn check_invariants(s: &Scenario, w: &World, step: u32, seen: &mut [EventTotals]) -> Result<(), String> {
    let p = &s.params;
    let d = w.dims;
    let n = d.lifters;
    for f in 0..d.factories {
        let l = f * n..(f + 1) * n;
        let (pos, cargo, health) = (&w.pos[l.clone()], &w.cargo[l.clone()], &w.health[l.clone()]);
        let bricks = &w.bricks[f * d.bricks..(f + 1) * d.bricks];
        let humans = &w.human_pos[f * d.humans.max(1)..f * d.humans.max(1) + d.humans];
        let shuttles = &w.shuttle[f * d.machines.max(1)..f * d.machines.max(1) + d.machines];
        let st = &w.stats[f];
        let floor = bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).count() as u32;
        let carried = bricks.iter().filter(|b| b.holder >= 0).count() as u32;
        if st.spawned != st.delivered + st.retired + floor + carried {
            return Err(format!(
                "step {step}, factory {f}: spawned {} != delivered {} + retired {} + on floor {floor} + carried {carried}",
                st.spawned, st.delivered, st.retired
            ));
        }
        for (b, brick) in bricks.iter().enumerate() {
            if brick.holder >= 0 {
                let h = brick.holder as usize;
                if cargo[h] != b as i32 {
                    return Err(format!(
                        "step {step}, factory {f}: brick {b} held by lifter {h}, whose cargo is {}",
                        cargo[h]
                    ));
                }
            } else if brick.holder != BRICK_ON_FLOOR && brick.holder != BRICK_DELIVERED {
                return Err(format!("step {step}, factory {f}: brick {b} has holder {}", brick.holder));
            }
        }
        let machine_boxes: Vec<_> = s.machines.iter().zip(shuttles).map(|(m, sh)| machine_box(m, sh.offset)).collect();
        for i in 0..n {
            let q = pos[i];
            let who = format!("step {step}, factory {f}, lifter {i} at {q:?}");
            if cargo[i] != NONE && (bricks[cargo[i] as usize].holder != i as i32 || health[i].active == 0) {
                return Err(format!(
                    "{who}: cargo {} but brick holder {} / active {}",
                    cargo[i], bricks[cargo[i] as usize].holder, health[i].active
                ));
            }
            if q.x < p.lifter_radius
                || q.y < p.lifter_radius
                || q.x > p.floor_w - p.lifter_radius
                || q.y > p.floor_h - p.lifter_radius
            {
                return Err(format!("{who}: overlaps a wall"));
            }
            if let Some(b) = s.boxes.iter().position(|b| circle_overlaps_box(q.x, q.y, p.lifter_radius, b)) {
                return Err(format!("{who}: overlaps box {b}"));
            }
            if let Some(t) =
                s.trucks.iter().position(|t| circle_overlaps_rect(q.x, q.y, p.lifter_radius, t.x0, t.y0, t.x1, t.y1))
            {
                return Err(format!("{who}: overlaps truck {t}"));
            }
            if let Some(m) =
                machine_boxes.iter().position(|b| circle_overlaps_rect(q.x, q.y, p.lifter_radius, b.0, b.1, b.2, b.3))
            {
                return Err(format!("{who}: overlaps machine {m}"));
            }
            if let Some(h) = humans.iter().position(|&h| circles_overlap(q, h, p.lifter_radius + p.human_radius)) {
                return Err(format!("{who}: overlaps human {h} at {:?}", humans[h]));
            }
            if let Some(j) = (0..i).find(|&j| dist2(q, pos[j]) < (2 * p.lifter_radius).pow(2)) {
                return Err(format!("{who}: overlaps lifter {j} at {:?}", pos[j]));
            }
            let k = f * n + i;
            let e = w.events[k];
            let charged = if p.per_contact != 0 { e.contacts } else { e.collisions };
            let mut want = collision_reward(p, charged);
            want += e.picked as f32 * p.reward_pick
                + e.dropped as f32 * p.reward_drop
                + e.bonus as f32 * p.reward_collection;
            if (w.reward[k] - want).abs() > 1e-5 {
                return Err(format!("{who}: reward {} but its events {e:?} are worth {want}", w.reward[k]));
            }
            let t = &mut seen[k];
            t.count_collisions(e.collisions, e.contacts);
            if e.contacts & !e.collisions != 0 {
                return Err(format!(
                    "{who}: contacts {:#x} began outside its collisions {:#x}",
                    e.contacts, e.collisions
                ));
            }
            t.picks += e.picked;
            t.drops += e.dropped;
            if *t != w.totals[k] {
                return Err(format!("{who}: totals {:?} but the events so far add up to {t:?}", w.totals[k]));
            }
        }
        for (h, &c) in humans.iter().enumerate() {
            let who = format!("step {step}, factory {f}, human {h} at {c:?}");
            if let Some(b) = s.boxes.iter().position(|b| circle_overlaps_box(c.x, c.y, p.human_radius, b)) {
                return Err(format!("{who}: inside box {b}"));
            }
            if let Some(m) =
                machine_boxes.iter().position(|b| circle_overlaps_rect(c.x, c.y, p.human_radius, b.0, b.1, b.2, b.3))
            {
                return Err(format!("{who}: overlaps machine {m}"));
            }
        }
    }
    let sum = Summary::of(s, w);
    if sum.bricks_on_floor + sum.bricks_carried + sum.bricks_delivered + sum.bricks_retired != sum.bricks_spawned {
        return Err(format!("step {step}: summary does not conserve bricks: {sum:?}"));
    }
    if let Some(k) = w.obs.iter().position(|x| !x.is_finite()) {
        return Err(format!("step {step}: observation float {k} is {}", w.obs[k]));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn bricks_are_conserved_and_nothing_overlaps(
        random_layout in any::<bool>(),
        bays in 2usize..7,
        seed in any::<u32>(),
        factories in 1usize..=3,
        rate in prop::sample::select(vec![0.0, 0.002, 0.02]),
        repair in prop::sample::select(vec![0u32, 25, 300]),
        max_steps in 80u32..400,
        period in prop::sample::select(vec![1u32, 2, 5]),
        demonstrator in any::<bool>(),
        partitions in any::<bool>(),
        stay in any::<bool>(),
    ) {
        let name = if random_layout { format!("random-{bays}") } else { "paper-4".to_string() };
        let mut cfg = ScenarioConfig::builtin(&name, seed).unwrap().unwrap();
        cfg.decision_period = period;
        cfg.max_steps = max_steps - max_steps % period;
        cfg.partitions = partitions;
        cfg.actions.stay = stay;
        cfg.faults.rate = rate;
        cfg.faults.repair_steps = repair;
        cfg.faults.scheduled = vec![ScheduledFaultConfig { lifter: 0, step: 40, repair_after: 60 }];
        let s = Scenario::compile(cfg, seed).unwrap();
        let mut env = CpuVecEnv::new(&s, factories).unwrap();
        let mut demo = lifters::demonstrator::Demonstrator::new(&s, factories);
        let mut a = vec![0u32; factories * s.lifters()];
        let mut seen = vec![EventTotals::default(); factories * s.lifters()];
        // A decision as `VecEnv::step` makes it, checked after each of its steps.
        for d in 0..500 / period {
            if demonstrator {
                demo.act(&s, env.world().unwrap(), &mut a);
            } else {
                random_actions(&s, factories, d, &mut a);
            }
            let w = env.world_mut();
            encode_actions(Actions::Discrete(&a), &mut w.actions);
            for k in 0..period {
                w.par_for_each_factory(|mut f| rules::dynamics_step(&s, &mut f));
                let r = check_invariants(&s, w, d * period + k, &mut seen);
                prop_assert!(r.is_ok(), "{name}, seed {seed}, demonstrator {demonstrator}: {}", r.unwrap_err());
            }
            w.par_for_each_factory(|mut f| rules::observe_factory(&s, &mut f));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, failure_persistence: None, ..ProptestConfig::default() })]

    /// Nobody waits forever. Lifters parked on the humans' walkways, standing still: no
    /// human holds its ground (not moving, not pausing, heading the same way) longer than
    /// it may wait before it turns back. And with the demonstrator driving, no lifter with
    /// work goes long without a delivery.
    #[test]
    fn no_lifter_or_human_waits_forever(seed in any::<u32>(), bays in 3usize..8, patience in 5u32..60) {
        let mut cfg = ScenarioConfig::builtin(&format!("random-{bays}"), seed).unwrap().unwrap();
        cfg.yield_patience = patience;
        cfg.actions.stay = true;
        // Parked lifters, each on a random point of a random walkway; a decision every step,
        // so that every step of the humans is seen.
        let s = Scenario::compile(ScenarioConfig { decision_period: 1, ..cfg.clone() }, seed).unwrap();
        let mut env = CpuVecEnv::new(&s, 1).unwrap();
        let mut rng = lifters::sim::rng::Sequence::new(seed, STREAM_TEST);
        for i in 0..s.lifters() {
            let route = s.routes[rng.next_u32() as usize % s.routes.len()];
            let k = rng.next_u32() % route.count;
            let (p0, p1) = (s.waypoints[(route.first + k) as usize], s.waypoints[(route.first + (k + 1) % route.count) as usize]);
            let u = rng.unit_f64();
            let at = Vec2i { x: p0.x + ((p1.x - p0.x) as f64 * u) as i32, y: p0.y + ((p1.y - p0.y) as f64 * u) as i32 };
            let w = env.world_mut();
            let clear = (0..i).all(|j| dist2(w.pos[j], at) >= (2 * R).pow(2)) && w.human_pos.iter().all(|&h| dist2(h, at) >= (R + HR).pow(2));
            if clear {
                w.pos[i] = at;
            }
        }
        let stay = vec![STAY; s.lifters()];
        let mut standing = vec![0u32; s.routes.len()];
        for t in 0..2000 {
            let before = env.world().unwrap().clone();
            env.step(Actions::Discrete(&stay)).unwrap();
            let w = env.world().unwrap();
            for (h, standing) in standing.iter_mut().enumerate() {
                let holds = w.human_pos[h] == before.human_pos[h]
                    && w.walk[h].target == before.walk[h].target
                    && w.walk[h].pause == 0
                    && before.walk[h].pause == 0;
                *standing = if holds { *standing + 1 } else { 0 };
                prop_assert!(*standing <= patience, "step {t}: human {h} has held its ground {standing} steps");
            }
        }
        // The demonstrator at work, at the default decision period.
        let s = Scenario::compile(cfg, seed).unwrap();
        let period = s.params.decision_period;
        let mut env = CpuVecEnv::new(&s, 1).unwrap();
        let mut demo = lifters::demonstrator::Demonstrator::new(&s, 1);
        let mut a = vec![0u32; s.lifters()];
        let mut without_delivery = vec![0u32; s.lifters()];
        for d in 0..2000 / period {
            let before = env.world().unwrap().clone();
            demo.act(&s, &before, &mut a);
            env.step(Actions::Discrete(&a)).unwrap();
            let w = env.world().unwrap();
            for (i, waiting) in without_delivery.iter_mut().enumerate() {
                let delivered = w.totals[i].drops > before.totals[i].drops;
                let owns = w.bricks.iter().enumerate().any(|(b, x)| x.holder == BRICK_ON_FLOOR && owner_of(&w.owner, b) == i as i32);
                let work = w.cargo[i] != NONE || owns;
                *waiting = if delivered || !work { 0 } else { *waiting + period };
                prop_assert!(*waiting <= 1200, "decision {d}: lifter {i} has had work and no delivery for {waiting} steps");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, failure_persistence: None, ..ProptestConfig::default() })]

    /// `mask_moves` is exact for what stands still: a move it allows, held for the
    /// decision, never meets a wall, a static box or a truck, whoever else moves. (That it
    /// masks what it should: `the_moves_into_something_within_the_decision_are_masked`.)
    #[test]
    fn an_allowed_move_never_meets_a_wall_a_box_or_a_truck(seed in any::<u32>(), bays in 2usize..7, random_layout in any::<bool>(), period in prop::sample::select(vec![1u32, 3, 5])) {
        let name = if random_layout { format!("random-{bays}") } else { "paper-6".to_string() };
        let mut cfg = ScenarioConfig::builtin(&name, seed).unwrap().unwrap();
        cfg.decision_period = period;
        cfg.max_steps = 600 * period;
        let s = Scenario::compile(cfg, seed).unwrap();
        let n = s.lifters();
        let mut env = CpuVecEnv::new(&s, 2).unwrap();
        let mut a = vec![0u32; 2 * n];
        let mut tried = 0;
        for d in 0..60 {
            random_actions(&s, 2, d, &mut a);
            let now = env.world().unwrap().clone();
            for (k, &bits) in now.unsafe_moves.iter().enumerate() {
                // Every allowed move of one lifter, the others holding their random moves.
                for m in (0..4).filter(|m| bits >> m & 1 == 0) {
                    let mut trial = a.clone();
                    trial[k] = m;
                    let mut copy = CpuVecEnv::from_world(&s, now.clone()).unwrap();
                    copy.step(Actions::Discrete(&trial)).unwrap();
                    let (t0, t1) = (now.totals[k], copy.world().unwrap().totals[k]);
                    prop_assert!(
                        (t1.wall, t1.obstacle, t1.truck) == (t0.wall, t0.obstacle, t0.truck),
                        "{name}, seed {seed}, decision {d}: lifter {k}'s allowed move {m} (mask {bits:04b}) hit a wall, box or truck"
                    );
                    tried += 1;
                }
            }
            env.step(Actions::Discrete(&a)).unwrap();
        }
        prop_assert!(tried > 0, "{name}: no allowed move tried");
    }
}

// ---------------------------------------------------------------------------------------
// Contacts: a collision is charged once when it begins (`collision_penalty`)

/// Lifter 0 pushes into the west wall for 20 steps, steps away and back, and pushes into
/// it again: 2 contacts and 21 blocked steps. Per contact, each contact costs the wall's penalty
/// once; per step, every blocked step does.
#[test]
fn a_contact_held_for_many_steps_is_one_contact() {
    for (penalty, charged_steps) in [(CollisionPenalty::PerContact, 2), (CollisionPenalty::PerStep, 21)] {
        let mut f = Factory::new(ScenarioConfig { collision_penalty: penalty, ..tiny(1) });
        f.put(0, R, 1500);
        let mut rewards = vec![];
        // Steps 0–19 push into the wall, 20 and 21 step out and back, 22 pushes again.
        let plan = std::iter::repeat_n(LEFT, 20).chain([RIGHT, LEFT, LEFT]);
        for (t, action) in plan.enumerate() {
            f.step(&[action]);
            let w = f.w();
            let blocked = !(20..22).contains(&t);
            assert_eq!(w.events[0].collisions, if blocked { HIT_WALL } else { 0 }, "{penalty:?}, step {t}");
            let begins = t == 0 || t == 22;
            assert_eq!(w.events[0].contacts, if begins { HIT_WALL } else { 0 }, "{penalty:?}, step {t}: contacts");
            rewards.push(w.reward[0]);
        }
        let t = f.w().totals[0];
        assert_eq!((t.wall, t.contact_wall), (21, 2), "{penalty:?}: blocked steps and contacts");
        let charged = rewards.iter().filter(|&&r| r == -0.1).count();
        assert_eq!(charged, charged_steps, "{penalty:?}: rewards {rewards:?}");
        assert!(rewards.iter().all(|&r| r == -0.1 || r == 0.0), "{penalty:?}: rewards {rewards:?}");
        let sum = f.summary();
        assert_eq!((sum.contacts.wall, sum.blocked_steps.wall), (2, 21), "{penalty:?}: summary");
        assert!((sum.mean_reward_per_lifter + 0.1 * charged_steps as f64).abs() < 1e-6, "{penalty:?}: {sum:?}");
    }
}

/// A contact with one kind of thing goes on while another begins: only the new kind is a
/// contact, and a reset ends every contact.
#[test]
fn contacts_begin_per_kind_and_end_with_the_episode() {
    let mut f = Factory::new(ScenarioConfig { max_steps: 4, ..tiny(2) });
    // Lifter 0 pushes into the west wall while lifter 1 closes in from the east; then
    // lifter 0 turns east into lifter 1.
    f.put(0, R, 1500);
    f.put(1, R + 2 * R + 40, 1500);
    f.step(&[LEFT, STAY]);
    assert_eq!((f.w().events[0].collisions, f.w().events[0].contacts), (HIT_WALL, HIT_WALL), "step 0");
    f.step(&[LEFT, LEFT]);
    assert_eq!(f.w().pos[1], at(R + 2 * R + 10, 1500), "step 1: lifter 1 closed in");
    assert_eq!((f.w().events[0].collisions, f.w().events[0].contacts), (HIT_WALL, 0), "step 1");
    f.step(&[RIGHT, STAY]);
    let e = f.w().events[0];
    assert_eq!((e.collisions, e.contacts), (HIT_LIFTER, HIT_LIFTER), "step 2: a new kind of contact");
    f.step(&[RIGHT, STAY]);
    assert_eq!(f.w().events[0].contacts, 0, "step 3: the lifter contact goes on");
    // Step 3 ends the 4-step episode; the reset clears every lifter's contacts.
    assert_eq!(f.w().contact, vec![0, 0], "contacts after the reset");
}
