//! A proposal is rejected when the new circle would overlap a wall, a box, a truck, a
//! moving machine, a human, or another lifter's old or proposed position. The reasons go
//! into `blocked` as a `HIT_*` mask.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::geometry::{circle_overlaps_rect, circles_overlap, machine_box};
use crate::sim::layout::{Params, Vec2i};
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[
        S::Boxes.read(),
        S::Trucks.read(),
        S::MoveGrid.read(),
        S::Machines.read(),
        F::Shuttle.read(),
        F::HumanPos.read(),
        F::Pos.read(),
        F::Proposal.read(),
        F::Blocked.write(),
    ],
};

pub fn resolve_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let r = p.lifter_radius;
    for i in 0..w.pos.len() {
        let q = w.proposal[i];
        if q == w.pos[i] {
            w.blocked[i] = 0;
            continue;
        }
        let mut hit = 0;
        if outside_walls(p, q, r) {
            hit |= HIT_WALL;
        }
        hit |= solid_hits(s, q, r);
        if s.machines.iter().zip(w.shuttle.iter()).any(|(path, sh)| {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            circle_overlaps_rect(q.x, q.y, r, x0, y0, x1, y1)
        }) {
            hit |= HIT_MACHINE;
        }
        if w.human_pos.iter().any(|&h| circles_overlap(q, h, r + p.human_radius)) {
            hit |= HIT_HUMAN;
        }
        let lifters = w.pos.iter().zip(w.proposal.iter()).enumerate();
        if lifters.filter(|&(j, _)| j != i).any(|(_, (&old, &new))| circles_overlap(q, old, 2 * r) || circles_overlap(q, new, 2 * r)) {
            hit |= HIT_LIFTER;
        }
        w.blocked[i] = hit;
    }
}

/// Whether a circle of radius `r` at `q` crosses a wall.
#[inline]
pub fn outside_walls(p: &Params, q: Vec2i, r: i32) -> bool {
    q.x < r || q.y < r || q.x > p.floor_w - r || q.y > p.floor_h - r
}

/// `HIT_OBSTACLE` and `HIT_TRUCK` bits for a circle of radius `r` at `q`: the static boxes
/// and truck bodies it would overlap (looked up in the scenario's broad-phase grid).
#[inline]
pub fn solid_hits(s: &Scenario, q: Vec2i, r: i32) -> u32 {
    let nb = s.boxes.len() as u32;
    let mut hit = 0;
    for &id in s.move_grid.near(q.x, q.y) {
        let (x0, y0, x1, y1) = s.solid_rect(id);
        if circle_overlaps_rect(q.x, q.y, r, x0, y0, x1, y1) {
            hit |= if id < nb { HIT_OBSTACLE } else { HIT_TRUCK };
        }
    }
    hit
}
