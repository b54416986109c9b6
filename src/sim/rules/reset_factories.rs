//! The in-place reset that `advance_clock` asks for in `requests`: lifters at their
//! jittered spawn points, humans at random waypoints, machines at random places on their
//! lanes (`reset`), and a fresh collection of bricks on the stock slots, rotated by a
//! random offset (`spawns`), with the exact bounds of each group of them (`brick_bounds`). Draws are keyed on the clock that `advance_clock` left: the
//! new episode at step 0 after a reset, the step that completed the collection otherwise.
//! On the GPU one thread per factory does it, returning at once in the many factories
//! that asked for nothing this step.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::layout::{Brick, BrickBounds, Health, Shuttle, Vec2i, Walk};
use crate::sim::rng::{RngKey, draw};
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Factory,
    phase: Phase::Dynamics,
    bindings: &[
        S::Spawns.read(),
        S::Routes.read(),
        S::Waypoints.read(),
        S::Machines.read(),
        S::Stock.read(),
        F::Clock.read(),
        F::Requests.read(),
        F::Pos.modify(),
        F::Vel.modify(),
        F::Cargo.modify(),
        F::Contact.modify(),
        F::Health.modify(),
        F::HumanPos.modify(),
        F::Walk.modify(),
        F::Shuttle.modify(),
        F::Bricks.modify(),
        F::BrickBounds.modify(),
        F::Stats.modify(),
    ],
};

pub fn reset_factories(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let rq = *w.requests;
    let c = *w.clock;
    let key = |step: u32, stream: u32, item: u32| RngKey { seed: p.seed, factory: w.f, episode: c.episode, step, stream, item };
    if rq.reset != 0 {
        let j = p.spawn_jitter;
        let span = 2 * j as u32 + 1;
        for (i, spawn) in s.spawns.iter().enumerate() {
            let jx = draw(key(c.step, STREAM_RESET_LIFTER, 2 * i as u32)) % span;
            let jy = draw(key(c.step, STREAM_RESET_LIFTER, 2 * i as u32 + 1)) % span;
            w.pos[i] = Vec2i { x: spawn.x + jx as i32 - j, y: spawn.y + jy as i32 - j };
            w.vel[i] = Vec2i::default();
            w.cargo[i] = NONE;
            w.contact[i] = 0;
            w.health[i] = Health { active: 1, repair_at: 0 };
        }
        for (h, route) in s.routes.iter().enumerate() {
            let start = draw(key(c.step, STREAM_RESET_HUMAN, h as u32)) % route.count;
            w.human_pos[h] = s.waypoints[(route.first + start) as usize];
            w.walk[h] = Walk { target: (start + 1) % route.count, pause: 0, waited: 0 };
        }
        for (m, path) in s.machines.iter().enumerate() {
            let r = draw(key(c.step, STREAM_RESET_MACHINE, m as u32));
            let dir = if r & 1 == 0 { 1 } else { -1 };
            w.shuttle[m] = Shuttle { offset: (r >> 1) as i32 % (path.length + 1), dir, waited: 0 };
        }
    }
    if rq.spawns != 0 {
        let slots = s.stock.len() as u32;
        let offset = draw(key(rq.step, STREAM_RESET_BRICKS, 0)) % slots;
        let group = BRICK_GROUP as usize;
        for (b, brick) in w.bricks.iter_mut().enumerate() {
            let at = s.stock[((b as u32 + offset) % slots) as usize];
            *brick = Brick { x: at.x, y: at.y, holder: BRICK_ON_FLOOR };
            let bounds = &mut w.brick_bounds[b / group];
            if b % group == 0 {
                *bounds = BrickBounds::EMPTY;
            }
            bounds.extend(at.x, at.y);
        }
        w.stats.spawned += rq.spawns * w.bricks.len() as u32;
    }
}
