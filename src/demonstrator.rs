//! The scripted demonstrator (DESIGN §4, "Demonstrations"): the policy that imitation
//! learning copies. It reads the full state, plans on a grid around the static boxes (A*
//! to its nearest owned brick, a precomputed distance field to the drop zones), and
//! avoids humans, machines and other lifters locally by checking every move against the
//! same collision rule the factory applies. Lifters decide in index order, each one
//! respecting the moves already chosen, so demonstrator lifters never collide with each
//! other when any safe move exists. Stuck lifters back off with a few random moves and
//! replan.

use crate::consts::*;
use crate::geometry::*;
use crate::layout::Vec2i;
use crate::rng::{RngKey, draw};
use crate::scenario::Scenario;
use crate::systems::{action_delta, machine_box};
use crate::world::World;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;

/// Grid cell side, cm.
const CELL: i32 = 50;
/// Replan at least this often, steps, so that paths notice failed lifters.
const REPLAN_EVERY: u32 = 60;
/// Steps without progress before backing off.
const STUCK_AFTER: u32 = 12;
/// Random moves made when backing off.
const BACK_OFF: u32 = 6;

/// Free space for a lifter centre, on a grid, and the distance to the nearest drop zone.
pub struct NavGrid {
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    /// 4-connected grid steps to the nearest drop-zone cell (u32::MAX: unreachable).
    to_drop: Vec<u32>,
}

impl NavGrid {
    pub fn new(s: &Scenario) -> Self {
        let p = &s.params;
        let nx = (p.floor_w / CELL) as usize;
        let ny = (p.floor_h / CELL) as usize;
        // A lifter "in" a cell may be up to half a cell off its centre.
        let inflate = p.lifter_radius + CELL * 3 / 4;
        let mut free = vec![false; nx * ny];
        for cy in 0..ny {
            for cx in 0..nx {
                let (x, y) = centre(cx, cy);
                let walls = x >= inflate && y >= inflate && x <= p.floor_w - inflate && y <= p.floor_h - inflate;
                free[cy * nx + cx] = walls
                    && !s.boxes.iter().any(|b| circle_overlaps_box(x, y, inflate, b))
                    && !s.trucks.iter().any(|t| circle_overlaps_rect(x, y, inflate, t.x0, t.y0, t.x1, t.y1));
            }
        }
        let mut to_drop = vec![u32::MAX; nx * ny];
        let mut queue = std::collections::VecDeque::new();
        for cy in 0..ny {
            for cx in 0..nx {
                let (x, y) = centre(cx, cy);
                let i = cy * nx + cx;
                let in_zone = s.trucks.iter().any(|t| x >= t.zone_x0 && x <= t.zone_x1 && y >= t.zone_y0 && y <= t.zone_y1);
                if free[i] && in_zone {
                    to_drop[i] = 0;
                    queue.push_back(i);
                }
            }
        }
        while let Some(i) = queue.pop_front() {
            for j in neighbours4(i, nx, ny) {
                if free[j] && to_drop[j] == u32::MAX {
                    to_drop[j] = to_drop[i] + 1;
                    queue.push_back(j);
                }
            }
        }
        NavGrid { nx, ny, free, to_drop }
    }

    fn cell_of(&self, p: Vec2i) -> usize {
        let cx = (p.x / CELL).clamp(0, self.nx as i32 - 1) as usize;
        let cy = (p.y / CELL).clamp(0, self.ny as i32 - 1) as usize;
        cy * self.nx + cx
    }

    fn centre_of(&self, i: usize) -> Vec2i {
        let (x, y) = centre(i % self.nx, i / self.nx);
        Vec2i { x, y }
    }

    /// A* from `start` to any free cell whose centre is within `radius` of `goal`, with
    /// `blocked` cells (near failed lifters) avoided. Returns the cells after `start`.
    fn plan(&self, start: Vec2i, goal: Vec2i, radius: i32, blocked: &dyn Fn(Vec2i) -> bool) -> Option<Vec<usize>> {
        let s = self.cell_of(start);
        let h = |i: usize| {
            let c = self.centre_of(i);
            let d = (c.x - goal.x).abs() + (c.y - goal.y).abs() - radius;
            (d.max(0) / CELL) as u32
        };
        let is_goal = |i: usize| dist2(self.centre_of(i), goal) <= radius * radius;
        let mut g = std::collections::HashMap::<usize, (u32, usize)>::new();
        let mut open = BinaryHeap::new();
        g.insert(s, (0, usize::MAX));
        open.push(Reverse((h(s), 0u32, s)));
        let mut expanded = 0usize;
        while let Some(Reverse((_, cost, i))) = open.pop() {
            if g.get(&i).is_some_and(|&(c, _)| c < cost) {
                continue;
            }
            if is_goal(i) && i != s {
                let mut path = vec![i];
                let mut at = i;
                while let Some(&(_, prev)) = g.get(&at) {
                    if prev == usize::MAX || prev == s {
                        break;
                    }
                    path.push(prev);
                    at = prev;
                }
                path.reverse();
                return Some(path);
            }
            expanded += 1;
            if expanded > 40_000 {
                return None;
            }
            for j in neighbours4(i, self.nx, self.ny) {
                if !self.free[j] || blocked(self.centre_of(j)) {
                    continue;
                }
                let c = cost + 1;
                if g.get(&j).is_none_or(|&(old, _)| c < old) {
                    g.insert(j, (c, i));
                    open.push(Reverse((c + h(j), c, j)));
                }
            }
        }
        None
    }
}

fn centre(cx: usize, cy: usize) -> (i32, i32) {
    (cx as i32 * CELL + CELL / 2, cy as i32 * CELL + CELL / 2)
}

fn neighbours4(i: usize, nx: usize, ny: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % nx, i / nx);
    [(x > 0).then(|| i - 1), (x + 1 < nx).then(|| i + 1), (y > 0).then(|| i - nx), (y + 1 < ny).then(|| i + nx)]
        .into_iter()
        .flatten()
}

/// What one lifter remembers between steps.
#[derive(Clone, Debug, Default)]
struct Memory {
    /// The brick it is heading for, or -1.
    target: i32,
    path: Vec<usize>,
    cursor: usize,
    planned_at: u32,
    last_pos: Vec2i,
    still: u32,
    back_off: u32,
    clock: u32,
}

/// The scripted policy for F factories.
pub struct Demonstrator {
    grid: Arc<NavGrid>,
    memory: Vec<Memory>,
    lifters: usize,
}

impl Demonstrator {
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let n = s.lifters();
        Demonstrator { grid: Arc::new(NavGrid::new(s)), memory: vec![Memory { target: NONE, ..Memory::default() }; factories * n], lifters: n }
    }

    /// Chooses every lifter's discrete action from the full state.
    pub fn act(&mut self, s: &Scenario, w: &World, actions: &mut [u32]) {
        let n = self.lifters;
        let grid = &self.grid;
        self.memory.par_chunks_mut(n).zip(actions.par_chunks_mut(n)).enumerate().for_each(|(f, (mem, out))| {
            let view = FactoryView::new(w, f);
            let mut proposals = [Vec2i::default(); MAX_LIFTERS as usize];
            for i in 0..n {
                let a = decide(s, grid, &view, &proposals[..i], i, &mut mem[i], f as u32);
                out[i] = a;
                let d = action_delta(&s.params, &[a]);
                let here = view.pos[i];
                proposals[i] = if view.active(i) { Vec2i { x: here.x + d.x, y: here.y + d.y } } else { here };
            }
        });
    }
}

/// One factory's slices of the state, read-only.
struct FactoryView<'a> {
    pos: &'a [Vec2i],
    cargo: &'a [i32],
    active: &'a [crate::layout::Health],
    humans: &'a [Vec2i],
    shuttle: &'a [crate::layout::Shuttle],
    bricks: &'a [crate::layout::Brick],
    owner: &'a [i32],
    step: u32,
    episode: u32,
}

impl<'a> FactoryView<'a> {
    fn new(w: &'a World, f: usize) -> Self {
        let d = w.dims;
        let l = f * d.lifters..(f + 1) * d.lifters;
        let per = |count: usize| f * crate::world::stride(count)..f * crate::world::stride(count) + count;
        FactoryView {
            pos: &w.pos[l.clone()],
            cargo: &w.cargo[l.clone()],
            active: &w.health[l],
            humans: &w.human_pos[per(d.humans)],
            shuttle: &w.shuttle[per(d.machines)],
            bricks: &w.bricks[per(d.bricks)],
            owner: &w.owner[per(d.bricks)],
            step: w.clock[f].step,
            episode: w.clock[f].episode,
        }
    }
    fn active(&self, i: usize) -> bool {
        self.active[i].active != 0
    }
}

/// How bad moving lifter i to `q` would be. `SAFE`: it breaks no collision rule against
/// the static world, against where movers may be after they move, and against every other
/// lifter's position and every move already chosen. When nothing is safe (boxed in by
/// movers that wait for it), the least bad move still decides whether only this lifter
/// collides or it drags a neighbour whose move was safe into a collision too.
fn risk(s: &Scenario, v: &FactoryView, chosen: &[Vec2i], i: usize, q: Vec2i) -> u32 {
    let p = &s.params;
    let r = p.lifter_radius;
    // A proposal that overlaps a lifter's position or chosen move rejects that lifter's move too.
    let lifter = v.pos.iter().enumerate().any(|(j, &l)| j != i && circles_overlap(q, l, 2 * r))
        || chosen.iter().any(|&c| circles_overlap(q, c, 2 * r));
    if lifter {
        return HITS_LIFTER;
    }
    let wall = q.x < r || q.y < r || q.x > p.floor_w - r || q.y > p.floor_h - r;
    let solid = s.boxes.iter().any(|b| circle_overlaps_box(q.x, q.y, r, b))
        || s.trucks.iter().any(|t| circle_overlaps_rect(q.x, q.y, r, t.x0, t.y0, t.x1, t.y1));
    // Where the movers are now, or (`ahead`) anywhere they may be after this step: a
    // machine only ever moves along its lane, so a lifter crossing the lane beside it is
    // safe, while a human may step any way.
    let mover = |ahead: bool| {
        s.machines.iter().zip(v.shuttle).any(|(path, sh)| {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            let next = if ahead { (sh.offset + sh.dir * path.speed).clamp(0, path.length) } else { sh.offset };
            let (a0, b0, a1, b1) = machine_box(path, next);
            circle_overlaps_rect(q.x, q.y, r, x0.min(a0), y0.min(b0), x1.max(a1), y1.max(b1))
        }) || v.humans.iter().any(|&h| circles_overlap(q, h, r + p.human_radius + ahead as i32 * (p.human_speed + 1)))
    };
    if wall || solid || mover(false) {
        HITS_SOMETHING
    } else if mover(true) {
        MAY_BE_HIT
    } else {
        SAFE
    }
}

const SAFE: u32 = 0;
/// A human or machine could step into it this step.
const MAY_BE_HIT: u32 = 1;
/// A wall, box, truck, human or machine where it stands now.
const HITS_SOMETHING: u32 = 2;
const HITS_LIFTER: u32 = 3;

/// The first of `actions` with the lowest risk.
fn least_risky(s: &Scenario, v: &FactoryView, chosen: &[Vec2i], i: usize, actions: impl Iterator<Item = u32>) -> (u32, u32) {
    let here = v.pos[i];
    let p = &s.params;
    actions
        .map(|a| {
            let d = action_delta(p, &[a]);
            (risk(s, v, chosen, i, Vec2i { x: here.x + d.x, y: here.y + d.y }), a)
        })
        .min_by_key(|&(r, _)| r)
        .map(|(r, a)| (a, r))
        .expect("at least one action")
}

/// Actions that move towards `d`, best first, then the rest.
fn preferences(d: Vec2i) -> [u32; 4] {
    let x = if d.x >= 0 { ACTION_RIGHT } else { ACTION_LEFT };
    let y = if d.y >= 0 { ACTION_FORWARD } else { ACTION_BACKWARD };
    let opposite = |a: u32| match a {
        ACTION_RIGHT => ACTION_LEFT,
        ACTION_LEFT => ACTION_RIGHT,
        ACTION_FORWARD => ACTION_BACKWARD,
        _ => ACTION_FORWARD,
    };
    let (first, second) = if d.x.abs() >= d.y.abs() { (x, y) } else { (y, x) };
    [first, second, opposite(second), opposite(first)]
}

fn decide(s: &Scenario, grid: &NavGrid, v: &FactoryView, chosen: &[Vec2i], i: usize, m: &mut Memory, f: u32) -> u32 {
    let p = &s.params;
    m.clock = m.clock.wrapping_add(1);
    if !v.active(i) {
        m.target = NONE;
        m.path.clear();
        return ACTION_FORWARD;
    }
    let here = v.pos[i];
    // Progress, not motion: a lifter shuffling between two spots (blocked on one axis, free
    // on the other) never repeats its exact position, yet gets nowhere.
    if (here.x - m.last_pos.x).abs() <= p.lifter_speed && (here.y - m.last_pos.y).abs() <= p.lifter_speed {
        m.still += 1;
    } else {
        m.still = 0;
        m.last_pos = here;
    }
    let rnd = |salt: u32| draw(RngKey { seed: p.seed ^ 0x5eed, factory: f, episode: v.episode, step: v.step, stream: STREAM_TEST, item: (i as u32) << 8 | salt });
    if m.still >= STUCK_AFTER && m.back_off == 0 {
        m.back_off = BACK_OFF;
        m.path.clear();
    }
    if m.back_off > 0 {
        m.back_off -= 1;
        let start = rnd(0) % 4;
        return least_risky(s, v, chosen, i, (0..4).map(|k| (start + k) % 4)).0;
    }

    let towards = if v.cargo[i] != NONE {
        m.target = NONE;
        m.path.clear();
        drop_direction(s, grid, here)
    } else {
        brick_direction(s, grid, v, i, m)
    };
    if towards.is_none() {
        // Waiting is not being stuck.
        m.still = 0;
    }
    let order = match towards {
        Some(d) => preferences(d),
        None if p.stay_action != 0 => return ACTION_STAY,
        // Idle with only the four moves: step back and forth on the spot.
        None => {
            if m.clock % 2 == 0 { [ACTION_LEFT, ACTION_RIGHT, ACTION_FORWARD, ACTION_BACKWARD] } else { [ACTION_RIGHT, ACTION_LEFT, ACTION_BACKWARD, ACTION_FORWARD] }
        }
    };
    match least_risky(s, v, chosen, i, order.into_iter()) {
        (_, r) if r != SAFE && p.stay_action != 0 => ACTION_STAY,
        (a, _) => a,
    }
}

/// Down the drop-zone distance field; straight into the zone once at its edge.
fn drop_direction(s: &Scenario, grid: &NavGrid, here: Vec2i) -> Option<Vec2i> {
    let c = grid.cell_of(here);
    if grid.to_drop[c] == 0 || grid.to_drop[c] == u32::MAX {
        // In a zone cell (or lost): aim at the nearest point well inside the nearest zone.
        let t = s.trucks.iter().map(|t| {
            let inset = |lo: i32, hi: i32, v: i32| v.clamp(lo + (hi - lo) / 4, hi - (hi - lo) / 4);
            Vec2i { x: inset(t.zone_x0, t.zone_x1, here.x), y: inset(t.zone_y0, t.zone_y1, here.y) }
        });
        let best = t.min_by_key(|&q| dist2(q, here))?;
        return Some(Vec2i { x: best.x - here.x, y: best.y - here.y });
    }
    let next = neighbours4(c, grid.nx, grid.ny).filter(|&j| grid.free[j]).min_by_key(|&j| grid.to_drop[j])?;
    let t = grid.centre_of(next);
    Some(Vec2i { x: t.x - here.x, y: t.y - here.y })
}

/// Towards the nearest owned floor brick, along a planned path, then straight at it; home
/// when it owns none.
fn brick_direction(s: &Scenario, grid: &NavGrid, v: &FactoryView, i: usize, m: &mut Memory) -> Option<Vec2i> {
    let p = &s.params;
    let target = crate::systems::goal_point(s, v.pos, v.cargo, v.bricks, v.owner, i);
    let Some(goal) = target else {
        return home_direction(s, grid, v, i, m);
    };
    let id = v.bricks.iter().position(|b| b.holder == BRICK_ON_FLOOR && b.x == goal.x && b.y == goal.y).map_or(NONE, |b| b as i32);
    let reach = p.lifter_radius + p.pick_reach;
    travel(s, grid, v, i, m, id, goal, reach + CELL, reach + 2 * CELL)
}

/// `Memory::target` while heading home.
const HOME: i32 = -3;

/// Back to its own spawn point while it has nothing to do, `None` once there. An idle
/// lifter that dithers wherever its last brick left it ends up parked on a drop zone or in
/// a walkway, where it blocks the lifters still working and the humans (who wait for it);
/// spawn points are validated clear of boxes, machine lanes, waypoints and each other.
fn home_direction(s: &Scenario, grid: &NavGrid, v: &FactoryView, i: usize, m: &mut Memory) -> Option<Vec2i> {
    let home = s.spawns[i];
    if dist2(v.pos[i], home) <= (2 * CELL) * (2 * CELL) {
        m.target = NONE;
        m.path.clear();
        return None;
    }
    travel(s, grid, v, i, m, HOME, home, CELL, 2 * CELL)
}

/// Along a planned path towards `goal` (target `id`), replanned when the target changes,
/// the path runs out or it is stale; straight at `goal` within `direct` of it.
#[allow(clippy::too_many_arguments)]
fn travel(s: &Scenario, grid: &NavGrid, v: &FactoryView, i: usize, m: &mut Memory, id: i32, goal: Vec2i, radius: i32, direct: i32) -> Option<Vec2i> {
    let p = &s.params;
    let here = v.pos[i];
    if dist2(here, goal) <= direct * direct {
        m.path.clear();
        return Some(Vec2i { x: goal.x - here.x, y: goal.y - here.y });
    }
    let stale = v.step.wrapping_sub(m.planned_at) >= REPLAN_EVERY;
    if id != m.target || m.cursor >= m.path.len() || stale {
        let failed: Vec<Vec2i> = (0..v.pos.len()).filter(|&j| !v.active(j)).map(|j| v.pos[j]).collect();
        let keep_out = 2 * p.lifter_radius + CELL / 2;
        let blocked = |c: Vec2i| failed.iter().any(|&q| circles_overlap(c, q, keep_out));
        m.path = grid.plan(here, goal, radius, &blocked).unwrap_or_default();
        m.cursor = 0;
        m.target = id;
        m.planned_at = v.step;
    }
    while m.cursor < m.path.len() {
        let c = grid.centre_of(m.path[m.cursor]);
        if (c.x - here.x).abs() <= p.lifter_speed / 2 && (c.y - here.y).abs() <= p.lifter_speed / 2 {
            m.cursor += 1;
        } else {
            return Some(Vec2i { x: c.x - here.x, y: c.y - here.y });
        }
    }
    Some(Vec2i { x: goal.x - here.x, y: goal.y - here.y })
}
