//! Exact integer geometry shared by the rules and the scenario checks. Every product stays
//! within i32 for floors up to `MAX_FLOOR_CM`, as it must in WGSL.

use crate::layout::{StaticBox, Vec2i};

/// Squared distance from a point to a box (0 inside).
#[inline]
pub fn dist2_point_box(px: i32, py: i32, x0: i32, y0: i32, x1: i32, y1: i32) -> i32 {
    let dx = (x0 - px).max(0).max(px - x1);
    let dy = (y0 - py).max(0).max(py - y1);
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
