//! Moving machines advance along their lanes, or wait when they would newly touch a
//! lifter or a human (old positions); one that has waited `yield_patience` steps
//! reverses, so that nothing it blocks is blocked for good.

use super::{Phase, Spec, Threads};
use crate::sim::geometry::{circle_overlaps_rect, machine_box};
use crate::sim::layout::{MachinePath, Shuttle, Vec2i};
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Machine,
    phase: Phase::Dynamics,
    bindings: &[S::Machines.read(), F::Pos.read(), F::HumanPos.read(), F::Shuttle.own()],
};

pub fn advance_machines(s: &Scenario, w: &mut FactoryMut) {
    for (m, path) in s.machines.iter().enumerate() {
        w.shuttle[m] = next_shuttle(s, path, w.shuttle[m], w.pos, w.human_pos);
    }
}

/// Where a machine will be after this rule: moved on, or where it was when that would
/// newly touch a lifter or a human — reversed once it has waited long enough. (The
/// demonstrator predicts machines with it.)
pub fn next_shuttle(s: &Scenario, path: &MachinePath, sh: Shuttle, lifters: &[Vec2i], humans: &[Vec2i]) -> Shuttle {
    let p = &s.params;
    let mut next = sh.offset + sh.dir * path.speed;
    let mut dir = sh.dir;
    if next >= path.length {
        next = path.length;
        dir = -1;
    }
    if next <= 0 {
        next = 0;
        dir = 1;
    }
    let now = machine_box(path, sh.offset);
    let then = machine_box(path, next);
    let blocked = lifters.iter().any(|&l| newly_overlaps(now, then, l, p.lifter_radius))
        || humans.iter().any(|&h| newly_overlaps(now, then, h, p.human_radius));
    if !blocked {
        Shuttle { offset: next, dir, waited: 0 }
    } else if sh.waited + 1 >= p.yield_patience {
        Shuttle { offset: sh.offset, dir: -sh.dir, waited: 0 }
    } else {
        Shuttle { waited: sh.waited + 1, ..sh }
    }
}

/// Whether a moving box would newly overlap a circle: overlapping at `next` but not at
/// `now`. Movers only yield to what they would newly touch, so two movers that overlap
/// at a reset can still separate.
#[inline]
pub fn newly_overlaps(now: (i32, i32, i32, i32), next: (i32, i32, i32, i32), c: Vec2i, r: i32) -> bool {
    circle_overlaps_rect(c.x, c.y, r, next.0, next.1, next.2, next.3)
        && !circle_overlaps_rect(c.x, c.y, r, now.0, now.1, now.2, now.3)
}
