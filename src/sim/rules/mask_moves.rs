//! Which discrete moves would run each lifter into something during the next decision:
//! ML-Agents' discrete action masking (`WriteDiscreteActionMask`), computed by the
//! environment on both paths and applied by a trainer whose config asks for it
//! (`mask_unsafe_moves`, `docs/learning.md`).
//!
//! Move `a`, held for the decision, carries the lifter's disc along the segment from where
//! it stands to `decision_period` steps away; every position the simulator will try lies
//! on that segment. The move is unsafe when the swept disc would cross a wall, overlap a
//! static box or a truck, or overlap a moving machine or a human where they stand now.
//! For walls, boxes and trucks this is exact: an allowed move is never blocked by them
//! within the decision. Machines and humans move meanwhile, so for them it is a
//! prediction from the present. Other lifters are left out: they move too, they are
//! decided in the same step, and each lifter's own rays see them.
//!
//! The bits are what the geometry says, all four set where every move is unsafe; a policy
//! that must still choose then masks nothing (`learn::model::mask_rows`). A failed lifter
//! has nothing set. All integer geometry, so both paths give the same bits.

use super::{Phase, Spec, Threads};
use crate::sim::geometry::{dist2_box_box, dist2_point_box, machine_box};
use crate::sim::layout::Vec2i;
use crate::sim::rules::propose_moves::move_delta;
use crate::sim::rules::resolve_moves::outside_walls;
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Observation,
    bindings: &[
        S::Boxes.read(),
        S::Trucks.read(),
        S::MaskGrid.read(),
        S::Machines.read(),
        F::Shuttle.read(),
        F::HumanPos.read(),
        F::Pos.read(),
        F::Health.read(),
        F::UnsafeMoves.write(),
    ],
};

pub fn mask_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let r = p.lifter_radius;
    let reach = p.decision_period as i32;
    for i in 0..w.pos.len() {
        if w.health[i].active == 0 {
            w.unsafe_moves[i] = 0;
            continue;
        }
        let from = w.pos[i];
        // Every solid a move of this decision can reach, from the broad-phase grid.
        let near = s.mask_grid.near(from.x, from.y);
        let mut bits = 0;
        for a in 0..4 {
            let d = move_delta(p, a);
            let to = Vec2i { x: from.x + reach * d.x, y: from.y + reach * d.y };
            let swept = (from.x.min(to.x), from.y.min(to.y), from.x.max(to.x), from.y.max(to.y));
            let hits = |b: (i32, i32, i32, i32)| dist2_box_box(swept, b) < r * r;
            let unsafe_move = outside_walls(p, to, r)
                || near.iter().any(|&id| hits(s.solid_rect(id)))
                || s.machines.iter().zip(w.shuttle.iter()).any(|(m, sh)| hits(machine_box(m, sh.offset)))
                || w.human_pos.iter().any(|h| {
                    let rsum = r + p.human_radius;
                    dist2_point_box(h.x, h.y, swept.0, swept.1, swept.2, swept.3) < rsum * rsum
                });
            bits |= (unsafe_move as u32) << a;
        }
        w.unsafe_moves[i] = bits;
    }
}
