//! A loaded active lifter whose centre is in a truck's drop zone delivers its brick. With
//! `restock_on_delivery` the brick goes back on the floor where it was picked up (its
//! group's bounds already hold that point), otherwise it is delivered for good.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[
        S::Trucks.read(),
        F::Pos.read(),
        F::Health.read(),
        F::Cargo.own(),
        F::Bricks.own(),
        F::Events.own(),
        F::Reward.own(),
        F::Totals.own(),
    ],
};

pub fn drop_bricks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let c = w.cargo[i];
        let l = w.pos[i];
        if c == NONE || w.health[i].active == 0 {
            continue;
        }
        let in_zone =
            s.trucks.iter().any(|t| l.x >= t.zone_x0 && l.x <= t.zone_x1 && l.y >= t.zone_y0 && l.y <= t.zone_y1);
        if in_zone {
            w.bricks[c as usize].holder = if p.restock_on_delivery != 0 { BRICK_ON_FLOOR } else { BRICK_DELIVERED };
            w.cargo[i] = NONE;
            w.events[i].dropped = 1;
            w.reward[i] += p.reward_drop;
            w.totals[i].drops += 1;
        }
    }
}
