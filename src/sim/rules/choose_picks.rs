//! Every empty active lifter chooses the lowest-index floor brick within reach that
//! lies in its own partition (any brick within reach when partitions are off).
//! A lifter skips a group of bricks whose bounds (`brick_bounds`) are out of its reach,
//! here and in the shader.

use super::assign_owners::nearest_active;
use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::geometry::dist2;
use crate::sim::layout::Vec2i;
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[F::Pos.read(), F::Health.read(), F::Cargo.read(), F::Bricks.read(), F::BrickBounds.read(), F::Candidate.write()],
};

pub fn choose_picks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let reach = p.lifter_radius + p.pick_reach;
    let group = BRICK_GROUP as usize;
    for i in 0..w.pos.len() {
        w.candidate[i] = NONE;
        if w.health[i].active == 0 || w.cargo[i] != NONE {
            continue;
        }
        let me = w.pos[i];
        // A group whose bounds are out of reach holds nothing to pick.
        let near = w.brick_bounds.iter().enumerate().filter(|(_, g)| g.within(me.x, me.y, reach));
        let bricks = near.flat_map(|(g, _)| g * group..((g + 1) * group).min(w.bricks.len()));
        for b in bricks {
            let brick = w.bricks[b];
            let at = Vec2i { x: brick.x, y: brick.y };
            if brick.holder == BRICK_ON_FLOOR
                && dist2(me, at) <= reach * reach
                && (p.partitions == 0 || nearest_active(w.pos, w.health, at) == i as i32)
            {
                w.candidate[i] = b as i32;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::consts::STREAM_TEST;
    use crate::sim::rng::Sequence;
    use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};

    /// The rule as docs/architecture.md#picks-drops-and-collections states it, lifter by lifter:
    /// the lowest-index floor brick
    /// within reach that the lifter owns.
    fn by_definition(s: &Scenario, w: &FactoryMut) -> Vec<i32> {
        let p = &s.params;
        let reach = p.lifter_radius + p.pick_reach;
        (0..w.pos.len())
            .map(|i| {
                if w.health[i].active == 0 || w.cargo[i] != NONE {
                    return NONE;
                }
                let mine = |b: &crate::sim::layout::Brick| {
                    let at = Vec2i { x: b.x, y: b.y };
                    b.holder == BRICK_ON_FLOOR
                        && dist2(w.pos[i], at) <= reach * reach
                        && (p.partitions == 0 || nearest_active(w.pos, w.health, at) == i as i32)
                };
                w.bricks.iter().position(mine).map_or(NONE, |b| b as i32)
            })
            .collect()
    }

    /// The scan that skips groups by their bounds chooses what the definition chooses, with
    /// and without partitions, on states where lifters crowd floor bricks, some failed and
    /// some loaded, and bricks were dropped away from the stock (which grows bounds).
    #[test]
    fn the_group_scan_chooses_as_the_definition() {
        let mut picked = [0usize; 2];
        for (k, partitions) in [1u32, 0].into_iter().enumerate() {
            let mut s = crate::sim::scenario::load("paper-6", 3).unwrap();
            s.params.partitions = partitions;
            let factories = 8;
            let mut env = CpuVecEnv::new(&s, factories).unwrap();
            let mut actions = vec![0u32; factories * s.lifters()];
            let mut rng = Sequence::new(5, STREAM_TEST);
            for t in 0..60 {
                random_actions(&s, factories, t, &mut actions);
                env.step(Actions::Discrete(&actions)).unwrap();
                let w = env.world_mut();
                for f in 0..factories {
                    w.with_factory(f, |mut w| {
                        let n = w.pos.len();
                        let bricks = w.bricks.len();
                        for i in 0..n {
                            // Half the loads fall where the lifter stands, away from the stock.
                            if w.cargo[i] != NONE && rng.next_u32().is_multiple_of(2) {
                                let (c, at) = (w.cargo[i] as usize, w.pos[i]);
                                w.cargo[i] = NONE;
                                w.lay_brick(c, at);
                            }
                        }
                        for i in 0..n {
                            // Next to a floor brick, if there is one.
                            let first = rng.next_u32() as usize % bricks;
                            let b = (0..bricks)
                                .map(|k| (first + k) % bricks)
                                .find(|&k| w.bricks[k].holder == BRICK_ON_FLOOR)
                                .unwrap_or(first);
                            let near = Vec2i { x: w.bricks[b].x, y: w.bricks[b].y };
                            let spread = 2 * (s.params.lifter_radius + s.params.pick_reach);
                            w.pos[i] = Vec2i {
                                x: (near.x + rng.range_i32(-spread, spread)).clamp(0, s.params.floor_w),
                                y: (near.y + rng.range_i32(-spread, spread)).clamp(0, s.params.floor_h),
                            };
                            // Failed for this one choice (failed lifters carry nothing).
                            w.health[i].active = 1;
                            match rng.next_u32() % 8 {
                                0 if w.cargo[i] == NONE => w.health[i].active = 0,
                                1 if w.cargo[i] == NONE && w.bricks[b].holder == BRICK_ON_FLOOR => {
                                    w.cargo[i] = b as i32;
                                    w.bricks[b].holder = i as i32;
                                }
                                _ => {}
                            }
                        }
                        let want = by_definition(&s, &w);
                        choose_picks(&s, &mut w);
                        for (i, (&got, &want)) in w.candidate.iter().zip(&want).enumerate() {
                            assert_eq!(got, want, "partitions {partitions}, step {t}, factory {f}, lifter {i}: candidate");
                        }
                        picked[k] += want.iter().filter(|&&c| c != NONE).count();
                    });
                }
            }
        }
        println!("lifters with a brick to choose (partitions on, off): {picked:?}");
        assert!(picked.iter().all(|&p| p > 200), "too few lifters had a brick to choose: {picked:?}");
    }
}
