//! A lifter picks its candidate unless a lower-index lifter chose the same brick.

use super::{Phase, Spec, Threads};
use crate::sim::consts::NONE;
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[
        F::Candidate.read(),
        F::Cargo.own(),
        F::Bricks.own(),
        F::Events.own(),
        F::Reward.own(),
        F::Totals.own(),
    ],
};

pub fn resolve_picks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let c = w.candidate[i];
        if c == NONE || w.candidate[..i].contains(&c) {
            continue;
        }
        w.cargo[i] = c;
        w.bricks[c as usize].holder = i as i32;
        w.events[i].picked = 1;
        w.reward[i] += p.reward_pick;
        w.totals[i].picks += 1;
    }
}
