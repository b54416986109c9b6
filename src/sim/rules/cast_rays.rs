//! Ray perception (ML-Agents' RayPerceptionSensor layout): per ray a one-hot of the
//! first thing hit, a miss flag and the hit fraction.
//!
//! Rays start at the lifter's centre and are `ray_length` cm long; each
//! reports the first thing it hits. Objects out of range are culled with exact integer
//! distances (identical on both paths); the rest are intersected in a fixed order —
//! walls, static boxes, trucks, moving machines, lifters, humans, bricks — where only a
//! strictly nearer hit replaces an earlier one. Ray directions and their reciprocals come
//! from the host, so no shader has to divide to set a ray up.
//!
//! No result depends on how a multiply-add rounds (`sim::fma`): walls and boxes are
//! `(a − b) · c` in f32, where no product feeds a sum, and circles (lifters, humans) are
//! hit in integers. The angular cull's sums do round, but it is conservative by margins
//! far above any rounding, so it never drops a ray that could hit.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::geometry::{dist2_point_box, machine_box};
use crate::sim::layout::{Params, Shuttle, Vec2i};
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Observation,
    bindings: &[
        S::Boxes.read(),
        S::Trucks.read(),
        S::RayGrid.read(),
        S::Machines.read(),
        F::Shuttle.read(),
        F::Pos.read(),
        F::HumanPos.read(),
        F::Bricks.read(),
        // The kernel skips a group of bricks whose bounds are out of range; the CPU, which
        // gathers the floor bricks once per factory, culls brick by brick.
        F::BrickBounds.read(),
        S::RayDirs.read(),
        F::Obs.write(),
    ],
};

pub fn cast_rays(s: &Scenario, w: &mut FactoryMut) {
    let mut hits = RayHits { dist: [0.0; MAX_RAYS as usize], tag: [0; MAX_RAYS as usize] };
    FLOOR_BRICKS.with_borrow_mut(|floor| {
        floor.clear();
        floor.extend(w.bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).map(|b| Vec2i { x: b.x, y: b.y }));
        let d = s.params.obs_len as usize;
        let base = rays_offset(&s.params);
        let length = s.params.ray_length as f32;
        for i in 0..w.pos.len() {
            cast_all(s, w.pos, w.human_pos, w.shuttle, floor, i, &mut hits);
            let out = &mut w.obs[i * d + base..(i + 1) * d];
            for (r, slot) in out.chunks_exact_mut(RAY_STRIDE as usize).enumerate() {
                slot.fill(0.0);
                if hits.tag[r] == NO_HIT {
                    slot[RAY_TAGS as usize] = 1.0;
                    slot[RAY_TAGS as usize + 1] = 1.0;
                } else {
                    slot[hits.tag[r] as usize] = 1.0;
                    slot[RAY_TAGS as usize + 1] = hits.dist[r] / length;
                }
            }
        }
    });
}

thread_local! {
    /// Per-thread scratch for `cast_rays`, so that a step allocates nothing once warm.
    static FLOOR_BRICKS: std::cell::RefCell<Vec<Vec2i>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Offset of the first ray's slot in an observation.
pub fn rays_offset(p: &Params) -> usize {
    (OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * p.neighbour_slots) as usize
}

/// min and max as plain comparisons: the values are never NaN, and unlike `f32::min` these
/// compile to single instructions and treat ±0 the same way everywhere.
#[inline(always)]
pub fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}
#[inline(always)]
pub fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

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
            enter = fmax(enter, fmin(t1, t2));
            exit = fmin(exit, fmax(t1, t2));
        }
    }
    // A comparison, not `max`, so that a hit at the origin is always +0.0.
    if exit < 0.0 || enter > exit { None } else { Some(if enter > 0.0 { enter } else { 0.0 }) }
}

/// Distance along a ray from `o` (integer cm) to a circle of radius `r` at `c`, or `None`
/// when it misses, lies behind or holds the origin.
///
/// Decided and measured in integers, so that no float rounding (a GPU driver's FMA
/// contraction included, `sim::fma`) can move a hit or its distance. With m = o − c and D
/// the ray's direction in fixed point (`RAY_DIR_ONE`), the ray hits when the origin is
/// outside the circle (|m|² ≥ r²), the ray points towards it (m·D ≤ 0) and it passes
/// within r of the centre (|m×D| ≤ r · RAY_DIR_ONE). The distance −m·d − √(r² − (m×d)²)
/// is formed in 1 / `RAY_DIST_ONE` cm with an exact integer square root. The circle must
/// lie within `ray_length + r` of the origin (the caller's range cull), which with the
/// bounds asserted in `sim::consts` keeps every product in range.
#[inline]
pub fn ray_circle(o: Vec2i, dir: &[f32; 4], c: Vec2i, r: i32) -> Option<f32> {
    let (mx, my) = (o.x - c.x, o.y - c.y);
    if mx * mx + my * my < r * r {
        return None;
    }
    // Exact: the components are multiples of 1 / RAY_DIR_ONE (`Scenario::ray_dirs`).
    let (dx, dy) = ((dir[0] * RAY_DIR_ONE as f32) as i32, (dir[1] * RAY_DIR_ONE as f32) as i32);
    let along = mx * dx + my * dy;
    let across = (mx * dy - my * dx).abs();
    if along > 0 || across > r * RAY_DIR_ONE {
        return None;
    }
    let shift = RAY_DIR_BITS - RAY_DIST_BITS;
    let (r_fixed, across) = (r * RAY_DIST_ONE, across >> shift);
    let half_chord = ((r_fixed - across) as u32 * (r_fixed + across) as u32).isqrt() as i32;
    let s = ((-along) >> shift) - half_chord;
    Some(if s > 0 { s as f32 * (1.0 / RAY_DIST_ONE as f32) } else { 0.0 })
}

/// Distance from inside the floor to its walls along a ray.
#[inline]
pub fn ray_walls(p: &Params, o: [f32; 2], dir: &[f32; 4]) -> f32 {
    let mut s = FAR;
    let size = [p.floor_w as f32, p.floor_h as f32];
    for axis in 0..2 {
        if dir[axis] > 0.0 {
            s = fmin(s, (size[axis] - o[axis]) * dir[axis + 2]);
        } else if dir[axis] < 0.0 {
            s = fmin(s, (0.0 - o[axis]) * dir[axis + 2]);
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

/// `floor` without a libm call (the default x86-64 target has no SSE4.1 `roundss`).
#[inline(always)]
fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    t - ((x < t as f32) as i32)
}

/// The rays (as a first index and a count, wrapping) that can hit something inside the
/// circle of radius `rho` around `(dx, dy)` relative to the origin. Conservative: the
/// margins are far larger than the error of the angle estimate, and every ray in the
/// range is still intersected exactly, so culling never changes a result.
#[inline(always)]
fn ray_range(dx: f32, dy: f32, rho: f32, rays: u32, rays_per_radian: f32) -> (i32, u32) {
    let d2 = dx * dx + dy * dy;
    if d2 <= (rho + 2.0) * (rho + 2.0) {
        return (0, rays);
    }
    let d = d2.sqrt();
    let phi = atan2_approx(dy, dx);
    // The half-angle is asin(x) for x = rho / d < 1; asin(x) / x grows with x, so it is at
    // most x · π/3 up to x = 1/2 and x · π/2 beyond.
    let x = rho / d;
    let slope = if x <= 0.5 { std::f32::consts::FRAC_PI_3 } else { std::f32::consts::FRAC_PI_2 };
    let alpha = x * slope + 0.002;
    // The rays whose angles lie within phi ± alpha: ceil of the low end to floor of the high.
    let k0 = -floor_i32(-(phi - alpha) * rays_per_radian);
    let k1 = floor_i32((phi + alpha) * rays_per_radian);
    (k0, ((k1 - k0 + 1).max(0) as u32).min(rays))
}

/// Intersects one object with the rays that can reach it, keeping strictly nearer hits.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit<F: Fn(&[f32; 4]) -> Option<f32>>(hits: &mut RayHits, dirs: &[[f32; 4]], of: [f32; 2], rays_per_radian: f32, centre: [f32; 2], rho: f32, tag: u32, test: F) {
    let rays = dirs.len() as u32;
    let (k0, count) = ray_range(centre[0] - of[0], centre[1] - of[1], rho, rays, rays_per_radian);
    let mut k = k0.rem_euclid(rays as i32) as usize;
    for _ in 0..count {
        if let Some(d) = test(&dirs[k])
            && (d < hits.dist[k] || (hits.tag[k] == NO_HIT && d <= hits.dist[k])) {
                hits.dist[k] = d;
                hits.tag[k] = tag;
            }
        k += 1;
        if k == rays as usize {
            k = 0;
        }
    }
}

/// Whether a box lies within `range` of a point (exact; axis rejection first).
#[inline(always)]
fn box_in_range(o: Vec2i, b: [i32; 4], range: i32) -> bool {
    o.x >= b[0] - range && o.x <= b[2] + range && o.y >= b[1] - range && o.y <= b[3] + range
        && dist2_point_box(o.x, o.y, b[0], b[1], b[2], b[3]) <= range * range
}

/// Casts every ray of lifter `i`. Objects are visited in the fixed order, each one only
/// for the rays that can reach it; a ray keeps the first strictly nearer hit, which is
/// exactly what one thread per ray testing every object in the same order computes.
/// `floor_bricks` are the positions of the bricks on the floor, in any order: two bricks
/// hit at the same distance give the same tag and fraction whichever comes first.
pub fn cast_all(s: &Scenario, pos: &[Vec2i], humans: &[Vec2i], shuttle: &[Shuttle], floor_bricks: &[Vec2i], i: usize, hits: &mut RayHits) {
    let p = &s.params;
    let o = pos[i];
    let of = [o.x as f32, o.y as f32];
    let l = p.ray_length;
    let lf = l as f32;
    let dirs = &s.ray_dirs[..];
    for (k, dir) in dirs.iter().enumerate() {
        let wall = ray_walls(p, of, dir);
        let (d, t) = if wall <= lf { (wall, TAG_OBSTACLE) } else { (lf, NO_HIT) };
        hits.dist[k] = d;
        hits.tag[k] = t;
    }
    let c = Caster { o, of, l, dirs, rays_per_radian: dirs.len() as f32 / std::f32::consts::TAU };
    for &id in s.ray_grid.near(o.x, o.y) {
        let tag = match s.boxes.get(id as usize) {
            Some(b) if b.kind == BOX_HEAVY_MACHINE => TAG_MACHINE,
            Some(_) => TAG_OBSTACLE,
            None => TAG_TRUCK,
        };
        let (x0, y0, x1, y1) = s.solid_rect(id);
        c.solid(hits, [x0, y0, x1, y1], tag);
    }
    for (path, sh) in s.machines.iter().zip(shuttle.iter()) {
        let (x0, y0, x1, y1) = machine_box(path, sh.offset);
        c.solid(hits, [x0, y0, x1, y1], TAG_MACHINE);
    }
    for (j, &at) in pos.iter().enumerate() {
        if j != i {
            c.circle(hits, at, p.lifter_radius, TAG_LIFTER);
        }
    }
    for &at in humans {
        c.circle(hits, at, p.human_radius, TAG_HUMAN);
    }
    let hb = p.brick_half;
    let reach = l + hb;
    // Bricks are small and many: reject on the axes first, in a tight loop.
    let rho = hb as f32 * std::f32::consts::SQRT_2 + 1.0;
    for &b in floor_bricks {
        if (b.x - o.x).abs() <= reach && (b.y - o.y).abs() <= reach {
            let r = [b.x - hb, b.y - hb, b.x + hb, b.y + hb];
            if dist2_point_box(o.x, o.y, r[0], r[1], r[2], r[3]) <= l * l {
                visit(hits, dirs, of, c.rays_per_radian, [b.x as f32, b.y as f32], rho, TAG_BRICK, |dir| ray_box(of, dir, r));
            }
        }
    }
}

/// One lifter's ray origin and table, for visiting objects.
struct Caster<'a> {
    o: Vec2i,
    of: [f32; 2],
    l: i32,
    dirs: &'a [[f32; 4]],
    rays_per_radian: f32,
}

impl Caster<'_> {
    #[inline(always)]
    fn solid(&self, hits: &mut RayHits, b: [i32; 4], tag: u32) {
        if box_in_range(self.o, b, self.l) {
            let centre = [(b[0] + b[2]) as f32 * 0.5, (b[1] + b[3]) as f32 * 0.5];
            let (w, h) = ((b[2] - b[0]) as f32, (b[3] - b[1]) as f32);
            let rho = 0.5 * (w * w + h * h).sqrt() + 1.0;
            let of = self.of;
            visit(hits, self.dirs, of, self.rays_per_radian, centre, rho, tag, |dir| ray_box(of, dir, b));
        }
    }
    #[inline(always)]
    fn circle(&self, hits: &mut RayHits, at: Vec2i, r: i32, tag: u32) {
        let (dx, dy) = (at.x - self.o.x, at.y - self.o.y);
        let reach = self.l + r;
        if dx.abs() <= reach && dy.abs() <= reach && dx * dx + dy * dy <= reach * reach {
            let o = self.o;
            visit(hits, self.dirs, self.of, self.rays_per_radian, [at.x as f32, at.y as f32], r as f32 + 1.0, tag, |dir| ray_circle(o, dir, at, r));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::geometry::dist2;
    use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};

    /// The definition, with no culling beyond the integer range tests: every object, in
    /// the fixed order, against every ray.
    fn cast_naive(s: &Scenario, pos: &[Vec2i], humans: &[Vec2i], shuttle: &[Shuttle], bricks: &[crate::sim::layout::Brick], i: usize) -> Vec<(u32, f32)> {
        let p = &s.params;
        let o = pos[i];
        let of = [o.x as f32, o.y as f32];
        let l = p.ray_length;
        let in_range = |b: [i32; 4]| dist2_point_box(o.x, o.y, b[0], b[1], b[2], b[3]) <= l * l;
        let mut solids: Vec<([i32; 4], u32)> = vec![];
        for b in &s.boxes {
            solids.push(([b.x0, b.y0, b.x1, b.y1], if b.kind == BOX_HEAVY_MACHINE { TAG_MACHINE } else { TAG_OBSTACLE }));
        }
        for t in &s.trucks {
            solids.push(([t.x0, t.y0, t.x1, t.y1], TAG_TRUCK));
        }
        for (path, sh) in s.machines.iter().zip(shuttle) {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            solids.push(([x0, y0, x1, y1], TAG_MACHINE));
        }
        let mut circles: Vec<(Vec2i, i32, u32)> = vec![];
        for (j, &c) in pos.iter().enumerate() {
            if j != i {
                circles.push((c, p.lifter_radius, TAG_LIFTER));
            }
        }
        for &c in humans {
            circles.push((c, p.human_radius, TAG_HUMAN));
        }
        let hb = p.brick_half;
        let floor: Vec<[i32; 4]> =
            bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).map(|b| [b.x - hb, b.y - hb, b.x + hb, b.y + hb]).collect();
        s.ray_dirs
            .iter()
            .map(|dir| {
                let wall = ray_walls(p, of, dir);
                let (mut best, mut tag) = if wall <= l as f32 { (wall, TAG_OBSTACLE) } else { (l as f32, NO_HIT) };
                let mut take = |d: Option<f32>, t: u32| {
                    if let Some(d) = d
                        && (d < best || (tag == NO_HIT && d <= best)) {
                            best = d;
                            tag = t;
                        }
                };
                for &(b, t) in &solids {
                    if in_range(b) {
                        take(ray_box(of, dir, b), t);
                    }
                }
                for &(c, r, t) in &circles {
                    if dist2(o, c) <= (l + r) * (l + r) {
                        take(ray_circle(o, dir, c, r), t);
                    }
                }
                for &b in &floor {
                    if in_range(b) {
                        take(ray_box(of, dir, b), TAG_BRICK);
                    }
                }
                (tag, best)
            })
            .collect()
    }

    #[test]
    fn culling_never_changes_a_hit() {
        let mut checked = 0;
        for name in ["paper-6", "random-8", "factory-16"] {
            let s = crate::sim::scenario::load(name, 5).unwrap();
            let mut env = CpuVecEnv::new(&s, 4).unwrap();
            let mut actions = vec![0u32; 4 * s.lifters()];
            for t in 0..120 {
                random_actions(&s, 4, t, &mut actions);
                env.step(Actions::Discrete(&actions)).unwrap();
                if t % 20 != 19 {
                    continue;
                }
                let w = env.world().unwrap();
                let d = w.dims;
                for f in 0..d.factories {
                    let pos = &w.pos[f * d.lifters..(f + 1) * d.lifters];
                    let humans = &w.human_pos[f * d.humans..(f + 1) * d.humans];
                    let shuttle = &w.shuttle[f * d.machines..(f + 1) * d.machines];
                    let bricks = &w.bricks[f * d.bricks..(f + 1) * d.bricks];
                    let floor: Vec<Vec2i> =
                        bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).map(|b| Vec2i { x: b.x, y: b.y }).collect();
                    for i in 0..d.lifters {
                        let mut hits = RayHits { dist: [0.0; MAX_RAYS as usize], tag: [0; MAX_RAYS as usize] };
                        cast_all(&s, pos, humans, shuttle, &floor, i, &mut hits);
                        for (k, (tag, dist)) in cast_naive(&s, pos, humans, shuttle, bricks, i).into_iter().enumerate() {
                            assert_eq!(
                                (hits.tag[k], hits.dist[k].to_bits()),
                                (tag, dist.to_bits()),
                                "{name} step {t} factory {f} lifter {i} ray {k}: culled ({}, {}) vs naive ({tag}, {dist})",
                                hits.tag[k],
                                hits.dist[k]
                            );
                            checked += (tag != NO_HIT) as usize;
                        }
                    }
                }
            }
        }
        assert!(checked > 1000, "only {checked} hits compared");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 4096, failure_persistence: None, ..Default::default() })]

        /// `ray_circle` against its geometry in f64, on circles placed at random, just off
        /// tangent (`graze` cm from r) and with the origin just off the rim (`rim`: g cm
        /// from r at angle θ), before rounding the centre to whole cm, and as far out as
        /// the caller's range cull lets them be. The integers treat the direction
        /// D / RAY_DIR_ONE as a unit vector; every direction of the table is within 3e-5
        /// of unit length (so a unit ray's hits differ only within r · 3e-5 of tangent).
        /// Against the ray of direction D / RAY_DIR_ONE: the same hits, exactly (every
        /// product is an integer below 2⁵³), so an overflow, a sign or a shift shows; and
        /// the distance within the fixed point's two floors plus what the half-chord moves
        /// by over the floored offset's step, which checks the formula.
        #[test]
        fn ray_circle_is_the_geometry_in_integers(
            rays in 1u32..=MAX_RAYS,
            ray in 0u32..MAX_RAYS,
            o in (0i32..=MAX_FLOOR_CM, 0i32..=MAX_FLOOR_CM),
            r in 1i32..=MAX_RADIUS_CM,
            ahead in -2000.0f64..20_500.0,
            offset in proptest::prop_oneof![-600.0f64..600.0, -20_500.0f64..20_500.0],
            graze in proptest::option::weighted(0.5, -2.0f64..2.0),
            rim in proptest::option::weighted(0.2, (-2.0f64..2.0, 0.0f64..std::f64::consts::TAU)),
        ) {
            let dirs = crate::sim::scenario::ray_dirs(rays);
            let dir = &dirs[(ray % rays) as usize];
            let one = RAY_DIR_ONE as f64;
            let (dx, dy) = (dir[0] as f64, dir[1] as f64);
            proptest::prop_assert!((dx * one).fract() == 0.0 && (dy * one).fract() == 0.0, "direction {dir:?} is not fixed point");
            let len = dx.hypot(dy);
            proptest::prop_assert!((len - 1.0).abs() <= 3e-5, "direction {dir:?} is {len} long");
            let side = graze.map_or(offset, |g| (r as f64 + g).copysign(offset));
            let (ahead, side) = rim.map_or((ahead, side), |(g, theta)| ((r as f64 + g) * theta.cos(), (r as f64 + g) * theta.sin()));
            let o = Vec2i { x: o.0, y: o.1 };
            let c = Vec2i {
                x: (o.x as f64 + (ahead * dx - side * dy) / len).round() as i32,
                y: (o.y as f64 + (ahead * dy + side * dx) / len).round() as i32,
            };
            let (mx, my) = ((o.x - c.x) as f64, (o.y - c.y) as f64);
            let rf = r as f64;
            proptest::prop_assume!(mx.hypot(my) <= (MAX_FLOOR_CM + r) as f64, "beyond the range cull");
            let outside = mx * mx + my * my >= rf * rf;
            let (along, across) = (mx * dx + my * dy, (mx * dy - my * dx).abs());
            let hit = outside && along <= 0.0 && across <= rf;
            let got = ray_circle(o, dir, c, r);
            let at = format!("o {o:?} c {c:?} r {r} direction {dir:?}");
            proptest::prop_assert_eq!(got.is_some(), hit, "{}: {:?}, across {}", at, got, across);
            if let Some(d) = got {
                let half_chord = |a: f64| (rf * rf - a * a).max(0.0).sqrt();
                let step = 1.0 / RAY_DIST_ONE as f64;
                let want = (-along - half_chord(across)).max(0.0);
                let spread = half_chord(across - step) - half_chord(across);
                let tolerance = 2.0 * step + spread;
                proptest::prop_assert!((d as f64 - want).abs() <= tolerance, "{at}: distance {d}, geometry {want} (tolerance {tolerance})");
            }
        }
    }

    #[test]
    fn a_ray_reports_the_nearest_thing() {
        let s = crate::sim::scenario::load("paper-1", 0).unwrap();
        // One lifter at the bay's spawn point, a human 5 m east of it: the east ray (ray 0)
        // hits the human at 5 m − 40 cm.
        let pos = [Vec2i { x: s.spawns[0].x, y: s.spawns[0].y }];
        let human = [Vec2i { x: pos[0].x + 500, y: pos[0].y }];
        let mut hits = RayHits { dist: [0.0; MAX_RAYS as usize], tag: [0; MAX_RAYS as usize] };
        cast_all(&s, &pos, &human, &[], &[], 0, &mut hits);
        assert_eq!(hits.tag[0], TAG_HUMAN);
        assert!((hits.dist[0] - 460.0).abs() < 1e-3, "{}", hits.dist[0]);
        // The south ray (ray 12 of 16) meets the truck's drop-zone edge: the truck body
        // starts 9 m below the spawn point.
        assert_eq!(hits.tag[12], TAG_TRUCK);
        assert!((hits.dist[12] - (pos[0].y - s.trucks[0].y1) as f32).abs() < 1e-3, "{}", hits.dist[12]);
    }
}
