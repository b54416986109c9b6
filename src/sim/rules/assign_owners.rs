//! Every floor brick's owner: the nearest active lifter (`NONE` for bricks that are
//! carried or delivered; docs/architecture.md#partitions-and-ownership). A group's owners share a word, a byte a brick
//! ([`owner_of`]), so that `observe` reads a word for four bricks; a group is one entity,
//! so that a word has one writer on the GPU.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::geometry::dist2;
use crate::sim::layout::{Health, Vec2i};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::BrickGroup,
    phase: Phase::Observation,
    bindings: &[F::Bricks.read(), F::Pos.read(), F::Health.read(), F::Owner.write()],
};

pub fn assign_owners(_s: &Scenario, w: &mut FactoryMut) {
    let group = BRICK_GROUP as usize;
    for (g, word) in w.owner.iter_mut().enumerate() {
        // Past the last brick a group's bytes stay "no owner".
        *word = NO_OWNERS;
        for (k, brick) in w.bricks.iter().enumerate().skip(g * group).take(group) {
            let owner = if brick.holder == BRICK_ON_FLOOR {
                nearest_active(w.pos, w.health, Vec2i { x: brick.x, y: brick.y })
            } else {
                NONE
            };
            let shift = (k - g * group) as u32 * OWNER_BITS;
            *word = (*word & !(OWNER_MASK << shift)) | ((owner as u32 & OWNER_MASK) << shift);
        }
    }
}

/// The owner of brick `b` in a factory's `owner` words (`NONE` for none): its byte, which
/// `OWNER_MASK` marks as none (`NONE`'s low byte, lifters being fewer).
#[inline]
pub fn owner_of(owner: &[u32], b: usize) -> i32 {
    let group = BRICK_GROUP as usize;
    let byte = (owner[b / group] >> ((b % group) as u32 * OWNER_BITS)) & OWNER_MASK;
    if byte == OWNER_MASK { NONE } else { byte as i32 }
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
