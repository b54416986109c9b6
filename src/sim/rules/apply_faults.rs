//! Scheduled and random failures, and repairs. A failing lifter's brick falls to the
//! floor where it stands, and its group's bounds grow to hold it.

use super::{Phase, Spec, Threads, key};
use crate::sim::consts::*;
use crate::sim::layout::{Health, Vec2i};
use crate::sim::rng::draw;
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

/// One GPU thread per factory: two lifters failing in one step may drop bricks of the
/// same group, whose bounds only one thread may grow.
pub const SPEC: Spec = Spec {
    threads: Threads::Factory,
    phase: Phase::Dynamics,
    bindings: &[
        S::Faults.read(),
        F::Pos.read(),
        F::Clock.read(),
        F::Health.modify(),
        F::Vel.modify(),
        F::Cargo.modify(),
        F::Bricks.modify(),
        F::BrickBounds.modify(),
    ],
};

pub fn apply_faults(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let step = w.clock.step;
    for i in 0..w.pos.len() {
        let h = w.health[i];
        if h.active == 0 {
            if h.repair_at != 0 && step >= h.repair_at {
                w.health[i] = Health { active: 1, repair_at: 0 };
            }
            continue;
        }
        let mut repair_after = 0;
        let mut fails = false;
        for f in &s.faults {
            if f.lifter == i as u32 && f.step == step {
                fails = true;
                repair_after = f.repair_after;
            }
        }
        if !fails && p.fault_threshold != 0 && draw(key(s, w, STREAM_FAULT, i as u32)) < p.fault_threshold {
            fails = true;
            repair_after = p.repair_steps;
        }
        if fails {
            w.health[i] = Health { active: 0, repair_at: if repair_after == 0 { 0 } else { step + repair_after } };
            w.vel[i] = Vec2i::default();
            let c = w.cargo[i];
            if c != NONE {
                let at = w.pos[i];
                w.lay_brick(c as usize, at);
                w.cargo[i] = NONE;
            }
        }
    }
}
