//! Ray perception. Rays start at the lifter's centre and are `ray_length` cm long; each
//! reports the first thing it hits. Candidate objects are culled first with exact integer
//! distances (identical on both paths), then intersected in f32 in a fixed order — walls,
//! static boxes, trucks, moving machines, lifters, humans, bricks — where only a strictly
//! nearer hit replaces an earlier one. Ray directions and their reciprocals come from the
//! host, so no shader has to divide to set a ray up.

use crate::consts::*;
use crate::geometry::dist2_point_box;
use crate::layout::{Brick, Params, Shuttle, Vec2i};
use crate::scenario::Scenario;
use crate::systems::machine_box;
use std::cell::RefCell;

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

/// What a lifter's rays can reach this step, culled by exact integer distance.
#[derive(Default)]
pub struct RayScene {
    origin: Vec2i,
    boxes: Vec<([i32; 4], u32)>,
    circles: Vec<(Vec2i, i32, u32)>,
    /// `boxes[..split]` are solids, `boxes[split..]` floor bricks.
    split: usize,
    length: i32,
}

thread_local! {
    static SCRATCH: RefCell<RayScene> = RefCell::new(RayScene::default());
}

impl RayScene {
    /// Runs `body` with the scene around lifter `i`, built in a per-thread buffer so that a
    /// step allocates nothing once the buffers have grown.
    pub fn with<R>(
        s: &Scenario,
        pos: &[Vec2i],
        humans: &[Vec2i],
        shuttle: &[Shuttle],
        bricks: &[Brick],
        i: usize,
        body: impl FnOnce(&RayScene) -> R,
    ) -> R {
        SCRATCH.with(|cell| {
            let mut scene = cell.borrow_mut();
            scene.gather(s, pos, humans, shuttle, bricks, i);
            body(&scene)
        })
    }

    fn gather(&mut self, s: &Scenario, pos: &[Vec2i], humans: &[Vec2i], shuttle: &[Shuttle], bricks: &[Brick], i: usize) {
        let p = &s.params;
        let o = pos[i];
        let l = p.ray_length;
        self.origin = o;
        self.length = l;
        self.boxes.clear();
        self.circles.clear();
        let mut add_box = |b: [i32; 4], tag: u32| {
            if dist2_point_box(o.x, o.y, b[0], b[1], b[2], b[3]) <= l * l {
                self.boxes.push((b, tag));
            }
        };
        for b in &s.boxes {
            let tag = if b.kind == BOX_HEAVY_MACHINE { TAG_MACHINE } else { TAG_OBSTACLE };
            add_box([b.x0, b.y0, b.x1, b.y1], tag);
        }
        for t in &s.trucks {
            add_box([t.x0, t.y0, t.x1, t.y1], TAG_TRUCK);
        }
        for (path, sh) in s.machines.iter().zip(shuttle.iter()) {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            add_box([x0, y0, x1, y1], TAG_MACHINE);
        }
        // Circles come after the boxes in the fixed order, bricks (boxes again) last.
        let boxes_before_circles = self.boxes.len();
        let mut add_circle = |c: Vec2i, r: i32, tag: u32| {
            let (dx, dy) = (c.x - o.x, c.y - o.y);
            if dx * dx + dy * dy <= (l + r) * (l + r) {
                self.circles.push((c, r, tag));
            }
        };
        for (j, &c) in pos.iter().enumerate() {
            if j != i {
                add_circle(c, p.lifter_radius, TAG_LIFTER);
            }
        }
        for &c in humans {
            add_circle(c, p.human_radius, TAG_HUMAN);
        }
        let hb = p.brick_half;
        for b in bricks {
            if b.holder == BRICK_ON_FLOOR {
                let r = [b.x - hb, b.y - hb, b.x + hb, b.y + hb];
                if dist2_point_box(o.x, o.y, r[0], r[1], r[2], r[3]) <= l * l {
                    self.boxes.push((r, TAG_BRICK));
                }
            }
        }
        self.split = boxes_before_circles;
    }

    /// The tag and hit fraction of one ray (`None` and 1.0 on a miss).
    pub fn cast(&self, dir: &[f32; 4], params: &Params) -> (Option<u32>, f32) {
        let o = [self.origin.x as f32, self.origin.y as f32];
        let l = self.length as f32;
        let mut best = l;
        let mut tag = None;
        let wall = ray_walls(params, o, dir);
        if wall <= best {
            best = wall;
            tag = Some(TAG_OBSTACLE);
        }
        let mut consider = |s: Option<f32>, t: u32| {
            if let Some(s) = s {
                if s < best || (tag.is_none() && s <= best) {
                    best = s;
                    tag = Some(t);
                }
            }
        };
        for &(b, t) in &self.boxes[..self.split] {
            consider(ray_box(o, dir, b), t);
        }
        for &(c, r, t) in &self.circles {
            consider(ray_circle(self.origin, dir, c, r), t);
        }
        for &(b, t) in &self.boxes[self.split..] {
            consider(ray_box(o, dir, b), t);
        }
        match tag {
            Some(t) => (Some(t), best / l),
            None => (None, 1.0),
        }
    }
}
