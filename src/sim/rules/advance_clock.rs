//! The factory's clock: deliveries complete collections (bonus to every lifter), every
//! lifter's step reward is added to what it earned since the last decision, and the
//! episode ends after `max_steps`. Laying out the new bricks and restarting the episode
//! is `reset_factories`' work, which this rule asks for in `requests`.

use super::{Phase, Spec, Threads};
use crate::sim::consts::BRICK_DELIVERED;
use crate::sim::layout::{Clock, ResetRequest};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Factory,
    phase: Phase::Dynamics,
    bindings: &[
        F::Bricks.read(),
        F::Clock.modify(),
        F::Stats.modify(),
        F::Events.modify(),
        F::Reward.modify(),
        F::DecisionReward.modify(),
        F::Requests.write(),
    ],
};

pub fn advance_clock(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let delivered: u32 = w.events.iter().map(|e| e.dropped).sum();
    let mut c = *w.clock;
    c.collection_delivered += delivered;
    w.stats.delivered += delivered;
    // Restocked on delivery, each delivered brick is on the floor again: spawned anew.
    w.stats.spawned += p.restock_on_delivery * delivered;
    let mut request = ResetRequest { reset: 0, spawns: 0, step: c.step };
    let collected = c.collection_delivered >= p.bricks;
    if collected {
        for (e, r) in w.events.iter_mut().zip(w.reward.iter_mut()) {
            e.bonus = 1;
            *r += p.reward_collection;
        }
        w.stats.collections += 1;
        c.collection_delivered = 0;
        request.spawns = 1 - p.restock_on_delivery;
    }
    // Decisions start on steps that are multiples of the period (episodes, and staggered
    // starts, begin on one).
    let first_of_decision = c.step.is_multiple_of(p.decision_period);
    for (sum, &r) in w.decision_reward.iter_mut().zip(w.reward.iter()) {
        *sum = if first_of_decision { r } else { *sum + r };
    }
    c.step += 1;
    c.done = (c.step >= p.max_steps) as u32;
    if c.done != 0 {
        // Bricks still in play are retired; a collection completed this very step is
        // replaced by a fresh one, all of it on the floor.
        let in_play =
            if collected { p.bricks } else { w.bricks.iter().filter(|b| b.holder != BRICK_DELIVERED).count() as u32 };
        w.stats.retired += in_play;
        w.stats.episodes += 1;
        c = Clock { step: 0, episode: c.episode + 1, collection_delivered: 0, done: c.done };
        request = ResetRequest { reset: 1, spawns: request.spawns + 1, step: 0 };
    }
    *w.clock = c;
    *w.requests = request;
}
