//! Accepted proposals become positions; every lifter's step events, collision counters
//! and reward start here. A contact begins where a kind of thing blocks a lifter that it
//! did not block the step before; per-contact penalties charge only those.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::layout::{Params, StepEvents, Vec2i};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[
        F::Blocked.read(),
        F::Proposal.read(),
        F::Pos.own(),
        F::Contact.own(),
        F::Totals.own(),
        F::Vel.write(),
        F::Events.write(),
        F::Reward.write(),
    ],
};

pub fn commit_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let hit = w.blocked[i];
        let q = w.proposal[i];
        if hit == 0 {
            w.vel[i] = Vec2i { x: q.x - w.pos[i].x, y: q.y - w.pos[i].y };
            w.pos[i] = q;
        } else {
            w.vel[i] = Vec2i::default();
        }
        let began = hit & !w.contact[i];
        w.contact[i] = hit;
        w.events[i] = StepEvents { collisions: hit, picked: 0, dropped: 0, bonus: 0, contacts: began };
        w.reward[i] = collision_reward(p, if p.per_contact != 0 { began } else { hit });
        w.totals[i].count_collisions(hit, began);
    }
}

/// The reward for a `HIT_*` mask: one penalty per kind of thing hit (a moving machine
/// costs the obstacle penalty), so rewards can be recomputed exactly from the counters.
#[inline]
pub fn collision_reward(p: &Params, hit: u32) -> f32 {
    let table = [
        (HIT_WALL, p.reward_wall),
        (HIT_OBSTACLE, p.reward_obstacle),
        (HIT_MACHINE, p.reward_obstacle),
        (HIT_TRUCK, p.reward_truck),
        (HIT_HUMAN, p.reward_human),
        (HIT_LIFTER, p.reward_lifter),
    ];
    let mut r = 0.0f32;
    for (bit, reward) in table {
        if hit & bit != 0 {
            r += reward;
        }
    }
    r
}
