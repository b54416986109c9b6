//! Ray perception. Rays start at the lifter's centre and are `ray_length` cm long; each
//! reports the first thing it hits. Objects out of range are culled with exact integer
//! distances (identical on both paths); the rest are intersected in f32 in a fixed order
//! — walls, static boxes, trucks, moving machines, lifters, humans, bricks — where only a
//! strictly nearer hit replaces an earlier one. Ray directions and their reciprocals come from the
//! host, so no shader has to divide to set a ray up.

use crate::consts::*;
use crate::geometry::dist2_point_box;
use crate::layout::{Brick, Params, Shuttle, Vec2i};
use crate::scenario::Scenario;
use crate::systems::machine_box;

/// Offset of the first ray's slot in an observation.
pub fn rays_offset(p: &Params) -> usize {
    (OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * p.neighbour_slots) as usize
}

/// Stand-in for infinity: WGSL implementations may assume finite floats.
pub const FAR: f32 = 1.0e30;

/// Distance along a ray (unit direction `d`, reciprocals `inv`) from `o` to where it
/// enters the box, or `None`. An origin inside the box hits at 0.
#[inline]
pub fn ray_box(o: [f32; 2], dir: &[f32; 4], b: [i32; 4]) -> Option<f32> {
    let mut enter = -FAR;
    let mut exit = FAR;
    for axis in 0..2 {
        let (lo, hi) = (b[axis] as f32, b[axis + 2] as f32);
        if dir[axis] == 0.0 {
            if o[axis] < lo || o[axis] > hi {
                return None;
            }
        } else {
            let t1 = (lo - o[axis]) * dir[axis + 2];
            let t2 = (hi - o[axis]) * dir[axis + 2];
            enter = enter.max(t1.min(t2));
            exit = exit.min(t1.max(t2));
        }
    }
    if exit < 0.0 || enter > exit { None } else { Some(enter.max(0.0)) }
}

/// Distance along a ray from `o` (integer cm) to a circle of radius `r` at `c`, or `None`
/// when it misses or lies behind.
#[inline]
pub fn ray_circle(o: Vec2i, dir: &[f32; 4], c: Vec2i, r: i32) -> Option<f32> {
    let (mx, my) = (o.x - c.x, o.y - c.y);
    let b = mx as f32 * dir[0] + my as f32 * dir[1];
    let cc = (mx * mx + my * my - r * r) as f32;
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let s = -b - disc.sqrt();
    if s < 0.0 { None } else { Some(s) }
}

/// Distance from inside the floor to its walls along a ray.
#[inline]
pub fn ray_walls(p: &Params, o: [f32; 2], dir: &[f32; 4]) -> f32 {
    let mut s = FAR;
    let size = [p.floor_w as f32, p.floor_h as f32];
    for axis in 0..2 {
        if dir[axis] > 0.0 {
            s = s.min((size[axis] - o[axis]) * dir[axis + 2]);
        } else if dir[axis] < 0.0 {
            s = s.min((0.0 - o[axis]) * dir[axis + 2]);
        }
    }
    s
}

/// First hits of all of one lifter's rays: distance along the ray (cm) and tag
/// (`NO_HIT` on a miss).
pub struct RayHits {
    pub dist: [f32; MAX_RAYS as usize],
    pub tag: [u32; MAX_RAYS as usize],
}

pub const NO_HIT: u32 = u32::MAX;

/// atan2 within 1e-5 rad (a minimax polynomial), for conservative culling only.
#[inline]
fn atan2_approx(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let a = ax.min(ay) / ax.max(ay);
    let s = a * a;
    let mut r = a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    if ay > ax {
        r = std::f32::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = std::f32::consts::PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// The rays (as a first index and a count, wrapping) that can hit something inside the
/// circle of radius `rho` around `(dx, dy)` relative to the origin. Conservative: the
/// margins are far larger than the error of the angle estimate, and every ray in the
/// range is still intersected exactly, so culling never changes a result.
#[inline]
fn ray_range(dx: f32, dy: f32, rho: f32, rays: u32) -> (i32, u32) {
    let d2 = dx * dx + dy * dy;
    if d2 <= (rho + 2.0) * (rho + 2.0) {
        return (0, rays);
    }
    let d = d2.sqrt();
    let phi = atan2_approx(dy, dx);
    // asin(x) ≤ x · π/2 on [0, 1].
    let alpha = (rho / d * std::f32::consts::FRAC_PI_2).min(std::f32::consts::PI) + 0.002;
    let step = std::f32::consts::TAU / rays as f32;
    let k0 = ((phi - alpha) / step).floor() as i32;
    let k1 = ((phi + alpha) / step).ceil() as i32;
    (k0, ((k1 - k0 + 1) as u32).min(rays))
}

/// Casts every ray of lifter `i`. Objects are visited in the fixed order, each one only
/// for the rays that can reach it; a ray keeps the first strictly nearer hit, which is
/// exactly what one thread per ray testing every object in the same order computes.
pub fn cast_all(s: &Scenario, pos: &[Vec2i], humans: &[Vec2i], shuttle: &[Shuttle], bricks: &[Brick], i: usize, hits: &mut RayHits) {
    let p = &s.params;
    let o = pos[i];
    let of = [o.x as f32, o.y as f32];
    let l = p.ray_length;
    let lf = l as f32;
    let rays = p.rays;
    for (k, dir) in s.ray_dirs.iter().enumerate() {
        let wall = ray_walls(p, of, dir);
        let (d, t) = if wall <= lf { (wall, TAG_OBSTACLE) } else { (lf, NO_HIT) };
        hits.dist[k] = d;
        hits.tag[k] = t;
    }
    let visit = |hits: &mut RayHits, centre: [f32; 2], rho: f32, tag: u32, test: &dyn Fn(&[f32; 4]) -> Option<f32>| {
        let (k0, count) = ray_range(centre[0] - of[0], centre[1] - of[1], rho, rays);
        for c in 0..count {
            let k = (k0 + c as i32).rem_euclid(rays as i32) as usize;
            if let Some(d) = test(&s.ray_dirs[k]) {
                if d < hits.dist[k] || (hits.tag[k] == NO_HIT && d <= hits.dist[k]) {
                    hits.dist[k] = d;
                    hits.tag[k] = tag;
                }
            }
        }
    };
    let visit_box = |hits: &mut RayHits, b: [i32; 4], tag: u32| {
        if dist2_point_box(o.x, o.y, b[0], b[1], b[2], b[3]) <= l * l {
            let centre = [(b[0] + b[2]) as f32 * 0.5, (b[1] + b[3]) as f32 * 0.5];
            let (w, h) = ((b[2] - b[0]) as f32, (b[3] - b[1]) as f32);
            let rho = 0.5 * (w * w + h * h).sqrt() + 1.0;
            visit(hits, centre, rho, tag, &|dir| ray_box(of, dir, b));
        }
    };
    for b in &s.boxes {
        let tag = if b.kind == BOX_HEAVY_MACHINE { TAG_MACHINE } else { TAG_OBSTACLE };
        visit_box(hits, [b.x0, b.y0, b.x1, b.y1], tag);
    }
    for t in &s.trucks {
        visit_box(hits, [t.x0, t.y0, t.x1, t.y1], TAG_TRUCK);
    }
    for (path, sh) in s.machines.iter().zip(shuttle.iter()) {
        let (x0, y0, x1, y1) = machine_box(path, sh.offset);
        visit_box(hits, [x0, y0, x1, y1], TAG_MACHINE);
    }
    let circles = pos.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &c)| (c, p.lifter_radius, TAG_LIFTER));
    for (c, r, tag) in circles.chain(humans.iter().map(|&c| (c, p.human_radius, TAG_HUMAN))) {
        let (dx, dy) = (c.x - o.x, c.y - o.y);
        if dx * dx + dy * dy <= (l + r) * (l + r) {
            visit(hits, [c.x as f32, c.y as f32], r as f32 + 1.0, tag, &|dir| ray_circle(o, dir, c, r));
        }
    }
    let hb = p.brick_half;
    for b in bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR) {
        visit_box(hits, [b.x - hb, b.y - hb, b.x + hb, b.y + hb], TAG_BRICK);
    }
}
