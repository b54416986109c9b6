//! Every lifter's observation except the rays (docs/architecture.md#observations, `docs/observations.md`).

use super::{Phase, Spec, Threads};
use super::assign_owners::owner_of;
use crate::sim::consts::*;
use crate::sim::geometry::dist2;
use crate::sim::layout::{Brick, Vec2i};
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};
use std::ops::Range;

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Observation,
    bindings: &[
        S::Trucks.read(),
        F::Pos.read(),
        F::Vel.read(),
        F::Cargo.read(),
        F::Health.read(),
        F::Bricks.read(),
        F::Owner.read(),
        F::Cells.read(),
        F::Neighbours.read(),
        F::Obs.write(),
    ],
};

/// The elements `start..start + len` of one lifter's observation.
fn section(start: u32, len: u32) -> Range<usize> {
    start as usize..(start + len) as usize
}

pub fn observe(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let d = p.obs_len as usize;
    let k = p.neighbour_slots as usize;
    let fw = p.floor_w as f32;
    let fh = p.floor_h as f32;
    let scale = p.floor_w.max(p.floor_h) as f32;
    let speed = p.lifter_speed as f32;
    for i in 0..w.pos.len() {
        let me = w.pos[i];
        let o = &mut w.obs[i * d..(i + 1) * d];
        let carrying = (w.cargo[i] != NONE) as u32 as f32;
        o[section(OBS_SELF, OBS_SELF_LEN)].copy_from_slice(&[
            me.x as f32 / fw,
            me.y as f32 / fh,
            w.vel[i].x as f32 / speed,
            w.vel[i].y as f32 / speed,
            carrying,
            w.health[i].active as f32,
        ]);
        let goal = match goal_point(s, w.pos, w.cargo, w.bricks, w.owner, i) {
            Some(t) => {
                let (dx, dy) = (t.x - me.x, t.y - me.y);
                let dist = ((dx * dx + dy * dy) as f32).sqrt();
                let (ux, uy) = if dist > 0.0 { (dx as f32 / dist, dy as f32 / dist) } else { (0.0, 0.0) };
                [ux, uy, dist / scale, 0.0]
            }
            None => [0.0, 0.0, 0.0, 1.0],
        };
        o[section(OBS_GOAL, OBS_GOAL_LEN)].copy_from_slice(&goal);
        let cell = w.cells[i];
        let (cdx, cdy) = if cell.area > 0.0 { ((cell.cx - me.x as f32) / fw, (cell.cy - me.y as f32) / fh) } else { (0.0, 0.0) };
        o[section(OBS_CELL, OBS_CELL_LEN)].copy_from_slice(&[cdx, cdy, cell.area / (fw * fh)]);
        for slot in 0..k {
            let j = w.neighbours[i * k + slot];
            let v = if j == NONE {
                [0.0; OBS_NEIGHBOUR_STRIDE as usize]
            } else {
                let n = w.pos[j as usize];
                [(n.x - me.x) as f32 / fw, (n.y - me.y) as f32 / fh, (w.cargo[j as usize] != NONE) as u32 as f32, 1.0]
            };
            o[section(OBS_NEIGHBOURS + slot as u32 * OBS_NEIGHBOUR_STRIDE, OBS_NEIGHBOUR_STRIDE)].copy_from_slice(&v);
        }
    }
}

/// Where lifter `i` should head: the nearest floor brick it owns (any floor brick with
/// partitions off) when empty, the nearest point of the nearest drop zone when loaded.
/// Exact squared distances; ties to the lower index.
pub fn goal_point(s: &Scenario, pos: &[Vec2i], cargo: &[i32], bricks: &[Brick], owner: &[u32], i: usize) -> Option<Vec2i> {
    let me = pos[i];
    let mut best: Option<(i32, Vec2i)> = None;
    let mut consider = |t: Vec2i| {
        let d = dist2(me, t);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, t));
        }
    };
    if cargo[i] == NONE {
        for (b, brick) in bricks.iter().enumerate() {
            let mine = s.params.partitions == 0 || owner_of(owner, b) == i as i32;
            if brick.holder == BRICK_ON_FLOOR && mine {
                consider(Vec2i { x: brick.x, y: brick.y });
            }
        }
    } else {
        for t in &s.trucks {
            consider(Vec2i { x: me.x.clamp(t.zone_x0, t.zone_x1), y: me.y.clamp(t.zone_y0, t.zone_y1) });
        }
    }
    best.map(|(_, t)| t)
}
