//! Every empty active lifter chooses the lowest-index floor brick within reach that
//! lies in its own partition (any brick within reach when partitions are off).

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
    bindings: &[F::Pos.read(), F::Health.read(), F::Cargo.read(), F::Bricks.read(), F::Candidate.write()],
};

pub fn choose_picks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let reach = p.lifter_radius + p.pick_reach;
    for i in 0..w.pos.len() {
        w.candidate[i] = NONE;
        if w.health[i].active == 0 || w.cargo[i] != NONE {
            continue;
        }
        let me = w.pos[i];
        for (b, brick) in w.bricks.iter().enumerate() {
            let at = Vec2i { x: brick.x, y: brick.y };
            if brick.holder == BRICK_ON_FLOOR
                && (at.x - me.x).abs() <= reach
                && (at.y - me.y).abs() <= reach
                && dist2(me, at) <= reach * reach
                && (p.partitions == 0 || nearest_active(w.pos, w.health, at) == i as i32)
            {
                w.candidate[i] = b as i32;
                break;
            }
        }
    }
}
