//! The scripted demonstrator (DESIGN §4, "Demonstrations"): the policy that imitation
//! learning copies. It reads the full state, plans on a grid around the static boxes (A*
//! to its nearest owned brick or, with none, back to its spawn point; a precomputed
//! distance field to the drop zones), with steps along human walkways costing extra, and
//! avoids humans, machines and other lifters locally by checking every move against the
//! same collision rule the factory applies, at the positions the movers will have (their
//! rules are deterministic given the state), and by keeping out of the way a human is
//! about to walk. Lifters decide in index order, each one respecting the moves already
//! chosen, so demonstrator lifters never collide with each other when any safe move
//! exists. Lifters that make no progress (including shuffling on the spot) back off with a
//! few random moves and replan.

use crate::sim::consts::*;
use crate::sim::geometry::*;
use crate::sim::layout::Vec2i;
use crate::sim::rng::{RngKey, draw};
use crate::sim::rules::advance_humans::human_move;
use crate::sim::rules::advance_machines::next_shuttle;
use crate::sim::rules::propose_moves::move_delta;
use crate::sim::rules::resolve_moves::{outside_walls, solid_hits};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryRef, World};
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

/// Extra cost of a grid step on a human's walkway. Humans wait for lifters, so a lifter
/// driving along a walkway holds up (or is cornered by) the human walking it; crossing one
/// costs a few cells, following it costs a detour.
const WALKWAY_COST: u32 = 1;

/// How far along its route a lifter keeps out of a walking human's way, cm. Humans wait
/// for lifters, so a lifter that lets one walk up to it beside a rack is cornered for
/// good: neither can ever move again.
const HUMAN_LOOKAHEAD: i32 = 300;

/// Free space for a lifter centre, on a grid, and the distance to the nearest drop zone.
pub struct NavGrid {
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    /// Cost of entering each cell: 1, more on walkways.
    cost: Vec<u32>,
    /// Cost of the cheapest 4-connected path to a drop-zone cell (u32::MAX: unreachable).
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
        let mut cost = vec![1u32; nx * ny];
        let near = p.lifter_radius + p.human_radius + CELL / 2;
        for route in &s.routes {
            let points = &s.waypoints[route.first as usize..(route.first + route.count) as usize];
            for (k, &a) in points.iter().enumerate() {
                let b = points[(k + 1) % points.len()];
                let (x0, x1) = ((a.x.min(b.x) - near).max(0), a.x.max(b.x) + near);
                let (y0, y1) = ((a.y.min(b.y) - near).max(0), a.y.max(b.y) + near);
                for cy in (y0 / CELL) as usize..((y1 / CELL) as usize + 1).min(ny) {
                    for cx in (x0 / CELL) as usize..((x1 / CELL) as usize + 1).min(nx) {
                        let (x, y) = centre(cx, cy);
                        if segment_distance(Vec2i { x, y }, a, b) < near as f32 {
                            cost[cy * nx + cx] = 1 + WALKWAY_COST;
                        }
                    }
                }
            }
        }
        let mut to_drop = vec![u32::MAX; nx * ny];
        let mut open = BinaryHeap::new();
        for cy in 0..ny {
            for cx in 0..nx {
                let (x, y) = centre(cx, cy);
                let i = cy * nx + cx;
                let in_zone =
                    s.trucks.iter().any(|t| x >= t.zone_x0 && x <= t.zone_x1 && y >= t.zone_y0 && y <= t.zone_y1);
                if free[i] && in_zone {
                    to_drop[i] = 0;
                    open.push(Reverse((0u32, i)));
                }
            }
        }
        // Dijkstra outwards from the zones: from j, entering i costs cost[i].
        while let Some(Reverse((d, i))) = open.pop() {
            if d > to_drop[i] {
                continue;
            }
            for j in neighbours4(i, nx, ny) {
                let c = d + cost[i];
                if free[j] && c < to_drop[j] {
                    to_drop[j] = c;
                    open.push(Reverse((c, j)));
                }
            }
        }
        NavGrid { nx, ny, free, cost, to_drop }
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
                let c = cost + self.cost[j];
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
        Demonstrator {
            grid: Arc::new(NavGrid::new(s)),
            memory: vec![Memory { target: NONE, ..Memory::default() }; factories * n],
            lifters: n,
        }
    }

    /// Chooses every lifter's discrete action from the full state.
    pub fn act(&mut self, s: &Scenario, w: &World, actions: &mut [u32]) {
        let n = self.lifters;
        let grid = &self.grid;
        self.memory.par_chunks_mut(n).zip(actions.par_chunks_mut(n)).enumerate().for_each(|(f, (mem, out))| {
            let view = FactoryView::new(s, w, f);
            let mut proposals = [Vec2i::default(); MAX_LIFTERS as usize];
            for i in 0..n {
                let a = decide(s, grid, &view, &proposals[..i], i, &mut mem[i], f as u32);
                out[i] = a;
                let d = move_delta(&s.params, a);
                let here = view.w.pos[i];
                proposals[i] = if view.active(i) { Vec2i { x: here.x + d.x, y: here.y + d.y } } else { here };
            }
        });
    }
}

/// One factory's state, read-only, and where its movers will be.
struct FactoryView<'a> {
    w: FactoryRef<'a>,
    /// Every machine's box and every human after the coming step's first rules. Movers
    /// react only to where lifters are now, so their next positions are known exactly;
    /// margins around where they are now would instead box lifters in beside a waiting
    /// machine or human.
    machines_next: Vec<(i32, i32, i32, i32)>,
    humans_next: Vec<Vec2i>,
    /// Every human's walk ahead (see [`walk_ahead`]).
    human_ways: Vec<[Vec2i; 3]>,
}

impl<'a> FactoryView<'a> {
    fn new(s: &Scenario, world: &'a World, f: usize) -> Self {
        let w = world.factory(f);
        let machines_next: Vec<_> = s
            .machines
            .iter()
            .zip(w.shuttle)
            .map(|(path, &sh)| machine_box(path, next_shuttle(s, path, sh, w.pos, w.human_pos).offset))
            .collect();
        let humans_next: Vec<Vec2i> = (0..s.routes.len())
            .map(|h| {
                let here = w.human_pos[h];
                if w.walk[h].pause > 0 {
                    return here;
                }
                human_move(s, h, here, w.walk[h], w.pos, machines_next.iter().copied()).map_or(here, |(next, _)| next)
            })
            .collect();
        let human_ways =
            humans_next.iter().zip(w.walk).enumerate().map(|(h, (&at, wk))| walk_ahead(s, h, at, wk.target)).collect();
        FactoryView { w, machines_next, humans_next, human_ways }
    }
    fn active(&self, i: usize) -> bool {
        self.w.health[i].active != 0
    }
}

fn rect_overlaps(c: Vec2i, r: i32, b: (i32, i32, i32, i32)) -> bool {
    circle_overlaps_rect(c.x, c.y, r, b.0, b.1, b.2, b.3)
}

/// The next `HUMAN_LOOKAHEAD` cm of human h's walk from `at`, as a polyline of three
/// points (repeated when it ends early).
fn walk_ahead(s: &Scenario, h: usize, at: Vec2i, target: u32) -> [Vec2i; 3] {
    let route = s.routes[h];
    let mut way = [at; 3];
    let mut left = HUMAN_LOOKAHEAD as f32;
    let mut t = target;
    let mut from = at;
    for point in way.iter_mut().skip(1) {
        let mut to = s.waypoints[(route.first + t) as usize];
        if to == from {
            t = (t + 1) % route.count;
            to = s.waypoints[(route.first + t) as usize];
        }
        let (dx, dy) = ((to.x - from.x) as f32, (to.y - from.y) as f32);
        let len = (dx * dx + dy * dy).sqrt();
        if len <= left {
            *point = to;
            left -= len;
            t = (t + 1) % route.count;
        } else {
            let k = left / len;
            *point = Vec2i { x: from.x + (dx * k) as i32, y: from.y + (dy * k) as i32 };
            left = 0.0;
        }
        from = *point;
    }
    way
}

/// Distance from `q` to the segment a–b, cm.
fn segment_distance(q: Vec2i, a: Vec2i, b: Vec2i) -> f32 {
    let (ux, uy) = ((b.x - a.x) as f32, (b.y - a.y) as f32);
    let (wx, wy) = ((q.x - a.x) as f32, (q.y - a.y) as f32);
    let len2 = ux * ux + uy * uy;
    let t = if len2 > 0.0 { ((wx * ux + wy * uy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (wx - t * ux, wy - t * uy);
    (ex * ex + ey * ey).sqrt()
}

/// Distance from `q` to the polyline `way`, cm.
fn distance_to_way(q: Vec2i, way: &[Vec2i; 3]) -> f32 {
    way.windows(2).map(|seg| segment_distance(q, seg[0], seg[1])).fold(f32::INFINITY, f32::min)
}

/// How bad moving lifter i to `q` would be: a tier, then how deep into a human's way.
/// `SAFE`: it breaks no collision rule against the static world, against where the movers
/// will be, and against every other lifter's position and every move already chosen, and
/// it keeps out of the way humans are about to walk. When nothing is safe, the least bad
/// move still decides whether only this lifter collides or it drags a neighbour whose
/// move was safe into a collision too.
fn risk(s: &Scenario, v: &FactoryView, chosen: &[Vec2i], i: usize, q: Vec2i) -> (u32, i32) {
    let p = &s.params;
    let r = p.lifter_radius;
    // A proposal that overlaps a lifter's position or chosen move rejects that lifter's move too.
    let lifter = v.w.pos.iter().enumerate().any(|(j, &l)| j != i && circles_overlap(q, l, 2 * r))
        || chosen.iter().any(|&c| circles_overlap(q, c, 2 * r));
    if lifter {
        return (HITS_LIFTER, 0);
    }
    let wall = outside_walls(p, q, r);
    let solid = solid_hits(s, q, r) != 0;
    let machine = v.machines_next.iter().any(|&b| rect_overlaps(q, r, b));
    let human = v.humans_next.iter().any(|&h| circles_overlap(q, h, r + p.human_radius));
    if wall || solid || machine || human {
        return (HITS_SOMETHING, 0);
    }
    // How deep into a human's way ahead: out of it first, then towards the goal.
    let berth = (r + p.human_radius + p.human_speed) as f32;
    let depth = v.human_ways.iter().map(|way| berth - distance_to_way(q, way)).fold(0.0f32, f32::max);
    if depth > 0.0 { (IN_HUMANS_WAY, depth.ceil() as i32) } else { (SAFE, 0) }
}

const SAFE: u32 = 0;
/// In the way a human is about to walk: allowed, but people get a berth where possible.
const IN_HUMANS_WAY: u32 = 1;
/// A wall, box, truck, human or machine (where the movers will be).
const HITS_SOMETHING: u32 = 2;
const HITS_LIFTER: u32 = 3;

/// The first of `actions` with the lowest risk, and that risk.
fn least_risky(
    s: &Scenario,
    v: &FactoryView,
    chosen: &[Vec2i],
    i: usize,
    actions: impl Iterator<Item = u32>,
) -> (u32, (u32, i32)) {
    let here = v.w.pos[i];
    let p = &s.params;
    actions
        .map(|a| {
            let d = move_delta(p, a);
            (a, risk(s, v, chosen, i, Vec2i { x: here.x + d.x, y: here.y + d.y }))
        })
        .min_by_key(|&(_, r)| r)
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
    let here = v.w.pos[i];
    // Progress, not motion: a lifter shuffling between two spots (blocked on one axis, free
    // on the other) never repeats its exact position, yet gets nowhere.
    if (here.x - m.last_pos.x).abs() <= p.lifter_speed && (here.y - m.last_pos.y).abs() <= p.lifter_speed {
        m.still += 1;
    } else {
        m.still = 0;
        m.last_pos = here;
    }
    let rnd = |salt: u32| {
        draw(RngKey {
            seed: p.seed ^ 0x5eed,
            factory: f,
            episode: v.w.clock.episode,
            step: v.w.clock.step,
            stream: STREAM_TEST,
            item: (i as u32) << 8 | salt,
        })
    };
    if m.still >= STUCK_AFTER && m.back_off == 0 {
        m.back_off = BACK_OFF;
        m.path.clear();
    }
    if m.back_off > 0 {
        m.back_off -= 1;
        let start = rnd(0) % 4;
        return least_risky(s, v, chosen, i, (0..4).map(|k| (start + k) % 4)).0;
    }

    let towards = if v.w.cargo[i] != NONE {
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
    let stay = || (p.stay_action != 0).then(|| risk(s, v, chosen, i, here));
    let mut order = match towards {
        Some(d) => preferences(d),
        None if stay() == Some((SAFE, 0)) => return ACTION_STAY,
        // Idle with only the four moves: step back and forth on the spot.
        None => {
            if m.clock.is_multiple_of(2) {
                [ACTION_LEFT, ACTION_RIGHT, ACTION_FORWARD, ACTION_BACKWARD]
            } else {
                [ACTION_RIGHT, ACTION_LEFT, ACTION_BACKWARD, ACTION_FORWARD]
            }
        }
    };
    if v.w.cargo[i] != NONE && towards.is_some() {
        // Every move that leads as far down the distance field ranks with the best: when a
        // machine waiting for this lifter blocks the way the field points, the equally
        // short way round comes before stepping back.
        order.sort_by_key(|&a| drop_rank(grid, here, move_delta(p, a)));
    }
    let (a, r) = least_risky(s, v, chosen, i, order.into_iter());
    // Standing still never collides, but may stand in a human's way as much as moving does.
    match stay() {
        Some(here_risk) if r != (SAFE, 0) && here_risk < r => ACTION_STAY,
        _ => a,
    }
}

/// What moving by `d` from `here` leaves to pay to the nearest drop zone.
fn drop_rank(grid: &NavGrid, here: Vec2i, d: Vec2i) -> u32 {
    let (c, j) = (grid.cell_of(here), grid.cell_of(Vec2i { x: here.x + d.x, y: here.y + d.y }));
    if j == c {
        grid.to_drop[c]
    } else if !grid.free[j] || grid.to_drop[j] == u32::MAX {
        u32::MAX
    } else {
        grid.cost[j] + grid.to_drop[j]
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
    let next = neighbours4(c, grid.nx, grid.ny)
        .filter(|&j| grid.free[j] && grid.to_drop[j] != u32::MAX)
        .min_by_key(|&j| grid.to_drop[j] + grid.cost[j])?;
    let t = grid.centre_of(next);
    Some(Vec2i { x: t.x - here.x, y: t.y - here.y })
}

/// Towards the nearest owned floor brick, along a planned path, then straight at it; home
/// when it owns none.
fn brick_direction(s: &Scenario, grid: &NavGrid, v: &FactoryView, i: usize, m: &mut Memory) -> Option<Vec2i> {
    let p = &s.params;
    let target = crate::sim::rules::observe::goal_point(s, v.w.pos, v.w.cargo, v.w.bricks, v.w.owner, i);
    let Some(goal) = target else {
        return home_direction(s, grid, v, i, m);
    };
    let id =
        v.w.bricks
            .iter()
            .position(|b| b.holder == BRICK_ON_FLOOR && b.x == goal.x && b.y == goal.y)
            .map_or(NONE, |b| b as i32);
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
    if dist2(v.w.pos[i], home) <= (2 * CELL) * (2 * CELL) {
        m.target = NONE;
        m.path.clear();
        return None;
    }
    travel(s, grid, v, i, m, HOME, home, CELL, 2 * CELL)
}

/// Along a planned path towards `goal` (target `id`), replanned when the target changes,
/// the path runs out or it is stale; straight at `goal` within `direct` of it.
#[allow(clippy::too_many_arguments)]
fn travel(
    s: &Scenario,
    grid: &NavGrid,
    v: &FactoryView,
    i: usize,
    m: &mut Memory,
    id: i32,
    goal: Vec2i,
    radius: i32,
    direct: i32,
) -> Option<Vec2i> {
    let p = &s.params;
    let here = v.w.pos[i];
    if dist2(here, goal) <= direct * direct {
        m.path.clear();
        return Some(Vec2i { x: goal.x - here.x, y: goal.y - here.y });
    }
    let stale = v.w.clock.step.wrapping_sub(m.planned_at) >= REPLAN_EVERY;
    if id != m.target || m.cursor >= m.path.len() || stale {
        let failed: Vec<Vec2i> = (0..v.w.pos.len()).filter(|&j| !v.active(j)).map(|j| v.w.pos[j]).collect();
        let keep_out = 2 * p.lifter_radius + CELL / 2;
        let blocked = |c: Vec2i| failed.iter().any(|&q| circles_overlap(c, q, keep_out));
        m.path = grid.plan(here, goal, radius, &blocked).unwrap_or_default();
        m.cursor = 0;
        m.target = id;
        m.planned_at = v.w.clock.step;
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
