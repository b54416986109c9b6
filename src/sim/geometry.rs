//! Exact integer geometry shared by the rules, the scenario checks and the demonstrator:
//! overlap tests, where a moving machine is, and a uniform grid over the static solids.
//! Every product stays within i32 for floors up to `MAX_FLOOR_CM`, as it must in WGSL.

use crate::sim::consts::{GRID_CELL, GRID_HEADER};
use crate::sim::layout::{MachinePath, StaticBox, Truck, Vec2i};

/// Where a moving machine's box (x0, y0, x1, y1) is when it is `offset` cm along its lane.
#[inline]
pub fn machine_box(p: &MachinePath, offset: i32) -> (i32, i32, i32, i32) {
    let x = p.ax + (p.bx - p.ax).signum() * offset;
    let y = p.ay + (p.by - p.ay).signum() * offset;
    (x, y, x + p.w, y + p.h)
}

/// Squared distance from a point to a box (0 inside).
#[inline]
pub fn dist2_point_box(px: i32, py: i32, x0: i32, y0: i32, x1: i32, y1: i32) -> i32 {
    let dx = (x0 - px).max(0).max(px - x1);
    let dy = (y0 - py).max(0).max(py - y1);
    dx * dx + dy * dy
}

/// Squared distance between two boxes (0 where they overlap). An axis-aligned segment is
/// a box of zero width: this is the distance from a straight move to a box, exactly.
#[inline]
pub fn dist2_box_box(a: (i32, i32, i32, i32), b: (i32, i32, i32, i32)) -> i32 {
    let dx = (b.0 - a.2).max(0).max(a.0 - b.2);
    let dy = (b.1 - a.3).max(0).max(a.1 - b.3);
    dx * dx + dy * dy
}

/// A circle overlaps a box when its centre is closer than r (touching is allowed).
#[inline]
pub fn circle_overlaps_rect(cx: i32, cy: i32, r: i32, x0: i32, y0: i32, x1: i32, y1: i32) -> bool {
    dist2_point_box(cx, cy, x0, y0, x1, y1) < r * r
}

#[inline]
pub fn circle_overlaps_box(cx: i32, cy: i32, r: i32, b: &StaticBox) -> bool {
    circle_overlaps_rect(cx, cy, r, b.x0, b.y0, b.x1, b.y1)
}

/// Two circles overlap when their centres are closer than the sum of their radii.
#[inline]
pub fn circles_overlap(a: Vec2i, b: Vec2i, rsum: i32) -> bool {
    let dx = a.x - b.x;
    let dy = a.y - b.y;
    dx * dx + dy * dy < rsum * rsum
}

#[inline]
pub fn dist2(a: Vec2i, b: Vec2i) -> i32 {
    let dx = a.x - b.x;
    let dy = a.y - b.y;
    dx * dx + dy * dy
}

/// Whether a circle of radius r swept from p to q enters box b (scenario checks only;
/// conservative at the box's corners).
pub fn segment_circle_overlaps_box(p: [i32; 2], q: [i32; 2], r: i32, b: &StaticBox) -> bool {
    let (x0, y0, x1, y1) = ((b.x0 - r) as f64, (b.y0 - r) as f64, (b.x1 + r) as f64, (b.y1 + r) as f64);
    let (px, py) = (p[0] as f64, p[1] as f64);
    let (dx, dy) = (q[0] as f64 - px, q[1] as f64 - py);
    let mut lo = 0.0f64;
    let mut hi = 1.0f64;
    for (o, d, a, b) in [(px, dx, x0, x1), (py, dy, y0, y1)] {
        if d == 0.0 {
            if o <= a || o >= b {
                return false;
            }
        } else {
            let (t0, t1) = ((a - o) / d, (b - o) / d);
            lo = lo.max(t0.min(t1));
            hi = hi.min(t0.max(t1));
        }
    }
    lo < hi
}

/// Exact integer square root (floor).
#[inline]
pub fn isqrt(n: i32) -> i32 {
    (n.max(0) as u32).isqrt() as i32
}

/// A uniform grid of `GRID_CELL`-sided cells over the static solids (boxes, then trucks),
/// built once per scenario. Each cell lists, in index order, the solids within some range
/// of any point of the cell, so a query near a point only looks at those. The lists are
/// exact supersets of what the range test admits, so using the grid never changes a
/// result.
///
/// Both paths read the same words, so the grid is a scene array of the GPU path too:
/// `[nx, ny, start of cell 0, …, start of cell nx·ny (the end), solid ids…]`, where the
/// starts index the same array. Cell (cx, cy) is entry `2 + cy·nx + cx`; an id below the
/// number of boxes is a box, the rest are `boxes + truck index`.
#[derive(Clone, Debug)]
pub struct SolidGrid {
    words: Vec<u32>,
}

impl SolidGrid {
    /// Lists, for every cell, the solids that come within `range` of the cell.
    pub fn new(floor_w: i32, floor_h: i32, boxes: &[StaticBox], trucks: &[Truck], range: i32) -> Self {
        let nx = (floor_w + GRID_CELL - 1) / GRID_CELL;
        let ny = (floor_h + GRID_CELL - 1) / GRID_CELL;
        let rects =
            boxes.iter().map(|b| (b.x0, b.y0, b.x1, b.y1)).chain(trucks.iter().map(|t| (t.x0, t.y0, t.x1, t.y1)));
        let rects: Vec<_> = rects.collect();
        let cells = (nx * ny) as usize;
        let mut starts = Vec::with_capacity(cells + 1);
        let mut ids = vec![];
        let first_id = GRID_HEADER + cells as u32 + 1;
        for cy in 0..ny {
            for cx in 0..nx {
                starts.push(first_id + ids.len() as u32);
                let (x0, y0) = (cx * GRID_CELL, cy * GRID_CELL);
                let (x1, y1) = (x0 + GRID_CELL, y0 + GRID_CELL);
                for (id, r) in rects.iter().enumerate() {
                    // Gap between the two rectangles on each axis, in i64: ranges can be
                    // as long as the floor.
                    let gx = (r.0 - x1).max(x0 - r.2).max(0) as i64;
                    let gy = (r.1 - y1).max(y0 - r.3).max(0) as i64;
                    if gx * gx + gy * gy <= (range as i64) * (range as i64) {
                        ids.push(id as u32);
                    }
                }
            }
        }
        starts.push(first_id + ids.len() as u32);
        let mut words = vec![nx as u32, ny as u32];
        words.extend(starts);
        words.extend(ids);
        SolidGrid { words }
    }

    /// The solids that may be within range of the point (x, y).
    #[inline]
    pub fn near(&self, x: i32, y: i32) -> &[u32] {
        let (nx, ny) = (self.words[0] as i32, self.words[1] as i32);
        let cx = (x / GRID_CELL).clamp(0, nx - 1);
        let cy = (y / GRID_CELL).clamp(0, ny - 1);
        let c = GRID_HEADER as usize + (cy * nx + cx) as usize;
        &self.words[self.words[c] as usize..self.words[c + 1] as usize]
    }
}

/// The packed words, as the GPU's scene buffer holds them.
impl AsRef<[u32]> for SolidGrid {
    fn as_ref(&self) -> &[u32] {
        &self.words
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_box_touching_is_not_overlap() {
        let b = StaticBox { x0: 100, y0: 100, x1: 200, y1: 200, kind: 0 };
        assert!(!circle_overlaps_box(25, 150, 75, &b));
        assert!(circle_overlaps_box(26, 150, 75, &b));
        // Corner: distance to (100, 100) is exactly 75 at (55, 40)? 45² + 60² = 75².
        assert!(!circle_overlaps_box(55, 40, 75, &b));
        assert!(circle_overlaps_box(56, 40, 75, &b));
    }

    #[test]
    fn swept_circle() {
        let b = StaticBox { x0: 100, y0: 100, x1: 200, y1: 200, kind: 0 };
        assert!(segment_circle_overlaps_box([0, 150], [300, 150], 10, &b));
        assert!(!segment_circle_overlaps_box([0, 50], [300, 50], 10, &b));
        assert!(segment_circle_overlaps_box([0, 95], [300, 95], 10, &b));
    }

    #[test]
    fn isqrt_is_exact() {
        for n in [0, 1, 2, 3, 4, 15, 16, 17, 800_000_000, 799_999_999] {
            let s = isqrt(n) as i64;
            assert!(s * s <= n as i64 && (s + 1) * (s + 1) > n as i64, "{n}");
        }
    }
}
