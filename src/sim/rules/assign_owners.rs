//! Every floor brick's owner: the nearest active lifter (`NONE` for bricks that are
//! carried or delivered), DESIGN §2.6.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::geometry::dist2;
use crate::sim::layout::{Health, Vec2i};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Brick,
    phase: Phase::Observation,
    bindings: &[F::Bricks.read(), F::Pos.read(), F::Health.read(), F::Owner.write()],
};

pub fn assign_owners(_s: &Scenario, w: &mut FactoryMut) {
    for (b, brick) in w.bricks.iter().enumerate() {
        w.owner[b] = if brick.holder == BRICK_ON_FLOOR {
            nearest_active(w.pos, w.health, Vec2i { x: brick.x, y: brick.y })
        } else {
            NONE
        };
    }
}

/// The active lifter nearest to `at` (exact squared distance, ties to the lower index),
/// or `NONE` when no lifter is active: the owner of a brick there.
#[inline]
pub fn nearest_active(pos: &[Vec2i], health: &[Health], at: Vec2i) -> i32 {
    let mut best = NONE;
    let mut best_d = i32::MAX;
    for (j, (&l, h)) in pos.iter().zip(health.iter()).enumerate() {
        let d = dist2(l, at);
        if h.active != 0 && d < best_d {
            best = j as i32;
            best_d = d;
        }
    }
    best
}
