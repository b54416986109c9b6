//! Every lifter's neighbour slots and partition cell: Voronoi partitions of the floor
//! among the active lifters (docs/architecture.md#partitions-and-ownership).
//!
//! Neighbourhood is decided exactly, in integers: cells i and j share an edge when the
//! part of their bisector that no other generator's half-plane cuts away, clipped to the
//! floor, has positive length. Working in coordinates relative to lifter i keeps every
//! coefficient within i32; the final comparisons of two fractions need 64-bit products,
//! which the WGSL twin forms from 32-bit halves. The cell polygon itself (for rendering,
//! its centroid and area) is clipped in f32, where a rounding error only moves a vertex.

use super::{Phase, Spec, Threads};
use crate::sim::consts::{MAX_CELL_VERTICES, MAX_LIFTERS, NONE};
use crate::sim::fma::{MulAdd, Unfused};
use crate::sim::geometry::dist2;
use crate::sim::layout::{CellStats, Health, Params, Vec2i};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Observation,
    bindings: &[F::Pos.read(), F::Health.read(), F::Neighbours.write(), F::Cells.write()],
};

pub fn assign_partitions(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let k = p.neighbour_slots as usize;
    for i in 0..w.pos.len() {
        neighbour_slots(p, w.pos, w.health, i, &mut w.neighbours[i * k..(i + 1) * k]);
        w.cells[i] = cell_stats(p, w.pos, w.health, i);
    }
}

/// The most vertices a cell can have, as an array length.
const MAX_VERTICES: usize = MAX_CELL_VERTICES as usize;

/// A bound `num / den` on the bisector parameter, with `den > 0`.
#[derive(Clone, Copy, Debug)]
struct Fraction {
    num: i32,
    den: i32,
}

/// `a < b` for fractions with positive denominators, exactly.
#[inline]
fn less(a: Fraction, b: Fraction) -> bool {
    (a.num as i64) * (b.den as i64) < (b.num as i64) * (a.den as i64)
}

/// Whether the cells of lifters i and j (both active) share an edge of positive length.
pub fn shares_edge(p: &Params, pos: &[Vec2i], health: &[Health], i: usize, j: usize) -> bool {
    let pi = pos[i];
    let qj = Vec2i { x: pos[j].x - pi.x, y: pos[j].y - pi.y };
    // The bisector is τ(t) = qj / 2 + t · perp(qj) with perp(q) = (-q.y, q.x); each
    // constraint below is `a · t ≤ b`.
    let mut lo: Option<Fraction> = None;
    let mut hi: Option<Fraction> = None;
    // Returns false once the interval is empty: no later constraint can reopen it.
    let mut constrain = |a: i32, b: i32| -> bool {
        if a == 0 {
            return b >= 0;
        }
        if a > 0 {
            let f = Fraction { num: b, den: a };
            if hi.is_none_or(|h| less(f, h)) {
                hi = Some(f);
            }
        } else {
            let f = Fraction { num: -b, den: -a };
            if lo.is_none_or(|l| less(l, f)) {
                lo = Some(f);
            }
        }
        match (lo, hi) {
            (Some(l), Some(h)) => less(l, h),
            _ => true,
        }
    };
    // The floor, doubled: 0 ≤ pi + τ ≤ floor on both axes.
    let floor = constrain(2 * qj.y, 2 * pi.x + qj.x)
        && constrain(-2 * qj.y, 2 * (p.floor_w - pi.x) - qj.x)
        && constrain(-2 * qj.x, 2 * pi.y + qj.y)
        && constrain(2 * qj.x, 2 * (p.floor_h - pi.y) - qj.y);
    if !floor {
        return false;
    }
    for (k, (&pk, hk)) in pos.iter().zip(health.iter()).enumerate() {
        if k == i || k == j || hk.active == 0 {
            continue;
        }
        let qk = Vec2i { x: pk.x - pi.x, y: pk.y - pi.y };
        // 2 qk·τ ≤ |qk|²  ⇔  2 (qk · perp(qj)) t ≤ |qk|² − qk·qj
        let a = 2 * (qk.y * qj.x - qk.x * qj.y);
        let b = (qk.x * qk.x + qk.y * qk.y) - (qk.x * qj.x + qk.y * qj.y);
        if !constrain(a, b) {
            return false;
        }
    }
    true
}

/// Fills `slots` with lifter i's neighbours, nearest first (ties to the lower index),
/// `NONE` past the last. Neighbours are the lifters whose cells share an edge with i's
/// when partitions are on, the nearest active lifters when they are off. A failed lifter
/// has no cell and no neighbours.
pub fn neighbour_slots(p: &Params, pos: &[Vec2i], health: &[Health], i: usize, slots: &mut [i32]) {
    slots.fill(NONE);
    if health[i].active == 0 || slots.is_empty() {
        return;
    }
    // Candidates in (distance, index) order; the first K that qualify fill the slots, so
    // far lifters are never tested once K neighbours are found.
    let mut cand = [(0i32, 0u32); MAX_LIFTERS as usize];
    let mut n = 0;
    for j in 0..pos.len() {
        if j != i && health[j].active != 0 {
            cand[n] = (dist2(pos[i], pos[j]), j as u32);
            n += 1;
        }
    }
    let cand = &mut cand[..n];
    let mut filled = 0;
    for c in 0..n {
        // Selection step: move the nearest remaining candidate to position c.
        let best = (c..n).min_by_key(|&x| cand[x]).expect("non-empty range");
        cand.swap(c, best);
        let j = cand[c].1 as usize;
        if p.partitions == 0 || shares_edge(p, pos, health, i, j) {
            slots[filled] = j as i32;
            filled += 1;
            if filled == slots.len() {
                return;
            }
        }
    }
}

/// Lifter i's cell as a convex polygon in floor coordinates (cm), counter-clockwise;
/// empty for a failed lifter.
pub fn cell_polygon(p: &Params, pos: &[Vec2i], health: &[Health], i: usize) -> Vec<[f32; 2]> {
    let mut buf = [[0.0f32; 2]; MAX_VERTICES];
    let n = clip_cell::<Unfused>(p, pos, health, i, &mut buf);
    let o = pos[i];
    buf[..n].iter().map(|v| [v[0] + o.x as f32, v[1] + o.y as f32]).collect()
}

/// Lifter i's cell, the floor clipped by every other active lifter's bisector, as a
/// polygon relative to it, into `out`; its vertex count. Every multiply-add is a
/// [`MulAdd::mad`] or [`MulAdd::dot2`], rounded as `M` says (`sim::fma`).
fn clip_cell<M: MulAdd>(p: &Params, pos: &[Vec2i], health: &[Health], i: usize, out: &mut [[f32; 2]; MAX_VERTICES]) -> usize {
    if health[i].active == 0 {
        return 0;
    }
    let o = pos[i];
    let (x0, y0) = (-o.x as f32, -o.y as f32);
    let (x1, y1) = ((p.floor_w - o.x) as f32, (p.floor_h - o.y) as f32);
    let mut a = [[0.0f32; 2]; MAX_VERTICES];
    a[..4].copy_from_slice(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
    let mut n = 4;
    for (j, (&pj, hj)) in pos.iter().zip(health.iter()).enumerate() {
        if j == i || hj.active == 0 || n == 0 {
            continue;
        }
        let qx = (pj.x - o.x) as f32;
        let qy = (pj.y - o.y) as f32;
        let q2 = M::dot2(qx, qx, qy, qy);
        let c = 0.5 * q2;
        // A bisector farther away than every vertex cannot cut the polygon; clipping by it
        // would copy the vertices unchanged, so skipping it changes no bit.
        let reach2 = a[..n].iter().map(|v| M::dot2(v[0], v[0], v[1], v[1])).fold(0.0f32, f32::max);
        if 0.25 * q2 > M::mad(reach2, 1.001, 1.0) {
            continue;
        }
        // Inside when q·v ≤ |q|² / 2.
        let side = |v: [f32; 2]| M::dot2(qx, v[0], qy, v[1]) - c;
        let mut m = 0;
        for e in 0..n {
            let u = a[e];
            let v = a[(e + 1) % n];
            let (su, sv) = (side(u), side(v));
            if su <= 0.0 {
                out[m] = u;
                m += 1;
            }
            if (su <= 0.0) != (sv <= 0.0) {
                let t = su / (su - sv);
                out[m] = [M::mad(t, v[0] - u[0], u[0]), M::mad(t, v[1] - u[1], u[1])];
                m += 1;
            }
        }
        a[..m].copy_from_slice(&out[..m]);
        n = m;
    }
    out[..n].copy_from_slice(&a[..n]);
    n
}

/// Centroid (floor cm) and area (cm²) of lifter i's cell; zero for a failed lifter.
pub fn cell_stats(p: &Params, pos: &[Vec2i], health: &[Health], i: usize) -> CellStats {
    cell_stats_rounded::<Unfused>(p, pos, health, i)
}

/// [`cell_stats`] with its multiply-adds rounded as `M` says (tests of `sim::fma`).
pub fn cell_stats_rounded<M: MulAdd>(p: &Params, pos: &[Vec2i], health: &[Health], i: usize) -> CellStats {
    let mut v = [[0.0f32; 2]; MAX_VERTICES];
    let n = clip_cell::<M>(p, pos, health, i, &mut v);
    let mut twice_area = 0.0f32;
    let mut cx = 0.0f32;
    let mut cy = 0.0f32;
    for e in 0..n {
        let a = v[e];
        let b = v[(e + 1) % n];
        let cross = M::dot2(a[0], b[1], -b[0], a[1]);
        twice_area += cross;
        cx = M::mad(a[0] + b[0], cross, cx);
        cy = M::mad(a[1] + b[1], cross, cy);
    }
    if twice_area <= 0.0 {
        return CellStats::default();
    }
    let o = pos[i];
    CellStats { cx: o.x as f32 + cx / (3.0 * twice_area), cy: o.y as f32 + cy / (3.0 * twice_area), area: 0.5 * twice_area }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::load;

    fn params() -> Params {
        load("paper-1", 0).unwrap().params
    }
    fn up(n: usize) -> Vec<Health> {
        vec![Health { active: 1, repair_at: 0 }; n]
    }
    fn at(v: &[(i32, i32)]) -> Vec<Vec2i> {
        v.iter().map(|&(x, y)| Vec2i { x, y }).collect()
    }

    #[test]
    fn a_row_of_three_has_two_edges() {
        let p = params();
        let pos = at(&[(5000, 10_000), (10_000, 10_000), (15_000, 10_000)]);
        let h = up(3);
        assert!(shares_edge(&p, &pos, &h, 0, 1));
        assert!(shares_edge(&p, &pos, &h, 1, 2));
        assert!(!shares_edge(&p, &pos, &h, 0, 2), "the middle cell separates the outer two");
        assert!(!shares_edge(&p, &pos, &h, 2, 0));
    }

    #[test]
    fn four_cocircular_lifters_touch_only_at_a_point() {
        // A square: diagonal cells meet at the centre, a vertex, not an edge.
        let p = params();
        let pos = at(&[(8000, 8000), (12_000, 8000), (12_000, 12_000), (8000, 12_000)]);
        let h = up(4);
        assert!(shares_edge(&p, &pos, &h, 0, 1));
        assert!(shares_edge(&p, &pos, &h, 0, 3));
        assert!(!shares_edge(&p, &pos, &h, 0, 2));
        assert!(!shares_edge(&p, &pos, &h, 1, 3));
    }

    #[test]
    fn a_failed_lifter_leaves_its_area_to_its_neighbours() {
        let p = params();
        let pos = at(&[(5000, 10_000), (10_000, 10_000), (15_000, 10_000)]);
        let mut h = up(3);
        let before = cell_stats(&p, &pos, &h, 0).area;
        h[1].active = 0;
        assert!(shares_edge(&p, &pos, &h, 0, 2));
        let after = cell_stats(&p, &pos, &h, 0).area;
        assert!(after > before * 1.3, "{before} -> {after}");
        let total: f32 = [0, 2].iter().map(|&i| cell_stats(&p, &pos, &h, i).area).sum();
        assert!((total - 4.0e8).abs() < 4.0e8 * 1e-5, "the two cells tile the floor: {total}");
        assert_eq!(cell_stats(&p, &pos, &h, 1), CellStats::default());
    }

    #[test]
    fn cells_tile_the_floor() {
        let p = params();
        let pos = at(&[(1234, 567), (9000, 12_000), (15_500, 3_300), (7000, 7000), (18_000, 19_000), (3000, 16_000)]);
        let h = up(6);
        let total: f32 = (0..6).map(|i| cell_stats(&p, &pos, &h, i).area).sum();
        assert!((total - 4.0e8).abs() < 4.0e8 * 1e-5, "{total}");
        // Symmetry of the exact test.
        for i in 0..6 {
            for j in 0..6 {
                if i != j {
                    assert_eq!(shares_edge(&p, &pos, &h, i, j), shares_edge(&p, &pos, &h, j, i), "{i} {j}");
                }
            }
        }
    }

    #[test]
    fn neighbour_slots_are_nearest_first() {
        let p = params();
        let pos = at(&[(10_000, 10_000), (13_000, 10_000), (10_000, 11_000), (6_000, 10_000)]);
        let h = up(4);
        let mut slots = [0i32; 4];
        neighbour_slots(&p, &pos, &h, 0, &mut slots);
        assert_eq!(slots, [2, 1, 3, NONE]);
    }
}
