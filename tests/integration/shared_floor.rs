//! The shared floor (`shared-N`): N lifters on one work area whose stations crowd closer
//! as N grows, so that the partitions shorten the trips, as the paper's scaling needs.

use lifters::demonstrator::Demonstrator;
use lifters::sim::layout::{Truck, Vec2i};
use lifters::sim::scenario::*;
use lifters::sim::vecenv::*;
use proptest::prelude::*;

fn shared(n: usize, seed: u32) -> Scenario {
    load(&format!("shared-{n}"), seed).unwrap()
}

/// Distance from `p` to the nearest point of a truck's drop zone, cm.
fn to_zone(p: Vec2i, t: &Truck) -> f64 {
    let gap = |lo: i32, hi: i32, v: i32| (lo - v).max(v - hi).max(0) as f64;
    gap(t.zone_x0, t.zone_x1, p.x).hypot(gap(t.zone_y0, t.zone_y1, p.y))
}

fn dist(a: Vec2i, b: Vec2i) -> f64 {
    ((a.x - b.x) as f64).hypot((a.y - b.y) as f64)
}

/// The mean over a fresh collection's bricks of the trip its owner makes: from where the
/// owner stands (its jittered start) to the brick, then to the drop zone nearest to it.
fn mean_owner_trip(s: &Scenario) -> f64 {
    let env = CpuVecEnv::new(s, 1).unwrap();
    let w = env.world_ref();
    let trips: Vec<f64> = w
        .bricks
        .iter()
        .map(|b| {
            let brick = Vec2i { x: b.x, y: b.y };
            // Ownership as `assign_owners`: the nearest lifter, ties to the lower index.
            let owner = w.pos.iter().min_by_key(|&&p| lifters::sim::geometry::dist2(p, brick)).unwrap();
            let drop = s.trucks.iter().map(|t| to_zone(brick, t)).fold(f64::INFINITY, f64::min);
            dist(*owner, brick) + drop
        })
        .collect();
    trips.iter().sum::<f64>() / trips.len() as f64
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// With partitions on, the owner of a brick has a shorter trip to deliver it the more
    /// lifters share the floor (the jittered starts vary with the seed).
    #[test]
    fn the_owners_trip_shortens_as_lifters_are_added(seed in any::<u32>()) {
        let trips: Vec<f64> = [1, 4, 6, 16].iter().map(|&n| mean_owner_trip(&shared(n, seed))).collect();
        prop_assert!(trips.windows(2).all(|t| t[1] < t[0]), "mean owner trips (cm) for 1, 4, 6, 16 lifters: {trips:?}");
    }
}

/// Bricks per lifter the demonstrator delivers in the paper's first five minutes on
/// `shared-n`, over `seeds` seeds.
fn demonstrator_bricks_per_lifter(n: usize, seeds: u32) -> f64 {
    let mut total = 0;
    for seed in 0..seeds {
        let s = shared(n, seed);
        let mut env = CpuVecEnv::new(&s, 1).unwrap();
        let mut demo = Demonstrator::new(&s, 1);
        let mut a = vec![0u32; n];
        for _ in 0..3000 / s.params.decision_period {
            demo.act(&s, env.world().unwrap(), &mut a);
            env.step(Actions::Discrete(&a)).unwrap();
        }
        total += Summary::of(&s, env.world().unwrap()).bricks_delivered;
    }
    total as f64 / (seeds as usize * n) as f64
}

/// The one calibration of the layout: on shared-1 the demonstrator delivers the paper's
/// one-agent figure, 20 ± 3 bricks in five minutes.
#[test]
fn shared_1_is_calibrated_to_the_papers_one_agent_figure() {
    let b = demonstrator_bricks_per_lifter(1, 3);
    assert!((17.0..=23.0).contains(&b), "the demonstrator delivers {b:.1} bricks in 5 minutes on shared-1");
}

/// More lifters on the floor, more bricks per lifter: the partitions shorten the trips.
#[test]
fn the_demonstrator_delivers_more_per_lifter_as_lifters_share_the_floor() {
    let per: Vec<f64> = [1, 4, 6].iter().map(|&n| demonstrator_bricks_per_lifter(n, 2)).collect();
    println!("demonstrator bricks per lifter on shared-1/4/6: {per:?}");
    assert!(per.windows(2).all(|p| p[1] > p[0]), "bricks per lifter on shared-1/4/6: {per:?}");
}
