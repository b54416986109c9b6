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
//! that must still choose then masks nothing (`learn::nn::model::mask_rows`). A failed lifter
//! has nothing set. All integer geometry, so both paths give the same bits.

use super::{Phase, Spec, Threads};
use crate::sim::geometry::{dist2_box_box, machine_box};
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
        // Where each move ends, and the box its disc's centre sweeps on the way.
        let ends: [Vec2i; 4] = std::array::from_fn(|a| {
            let d = move_delta(p, a as u32);
            Vec2i { x: from.x + reach * d.x, y: from.y + reach * d.y }
        });
        let sweeps = ends.map(|to| (from.x.min(to.x), from.y.min(to.y), from.x.max(to.x), from.y.max(to.y)));
        // The moves whose sweep comes within `range` of box `b`, as bits; all four moves
        // in one pass over the objects, as the shader reads each object once.
        let near_box = |b: (i32, i32, i32, i32), range: i32| -> u32 {
            (0..4).map(|a| ((dist2_box_box(sweeps[a], b) < range * range) as u32) << a).fold(0, |x, y| x | y)
        };
        let mut bits = (0..4).map(|a| (outside_walls(p, ends[a], r) as u32) << a).fold(0, |x, y| x | y);
        // Every solid a move of this decision can reach, from the broad-phase grid.
        for &id in s.mask_grid.near(from.x, from.y) {
            bits |= near_box(s.solid_rect(id), r);
        }
        for (m, sh) in s.machines.iter().zip(w.shuttle.iter()) {
            bits |= near_box(machine_box(m, sh.offset), r);
        }
        // A human is a point: a box of no size.
        for h in w.human_pos.iter() {
            bits |= near_box((h.x, h.y, h.x, h.y), r + p.human_radius);
        }
        w.unsafe_moves[i] = bits;
    }
}
