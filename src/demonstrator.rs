//! The scripted demonstrator (docs/architecture.md#the-demonstrator): the policy that imitation
//! learning copies. It reads the full state and plans a whole decision ahead.
//!
//! - **Where to go.** An empty lifter heads for its nearest owned floor brick, a loaded
//!   one for the nearest drop zone, one with nothing to do for its spawn point. Distances
//!   are grid distance fields around the static boxes (cells of 50 cm; steps along human
//!   walkways cost extra), computed once per goal and shared, or per factory while a
//!   failed lifter stands in the way.
//! - **How.** Every candidate move is tried in a copy of the factory: the factory's own
//!   rules run for the decision's `decision_period` steps with the move held, the lifters
//!   already decided holding their new moves and the others their last ones. Movers,
//!   human pauses and faults are functions of the state, so the copy sees exactly where
//!   everything will be. A move that collides loses to one that does not; then a pick or
//!   a delivery during the decision wins; then the smallest distance left. Lifters decide
//!   in index order, each respecting the moves already chosen, so demonstrator lifters do
//!   not collide with each other when any safe move exists.
//! - **Unsticking.** A lifter whose distance has not improved for a while backs off with
//!   a few random safe moves.
//!
//! It works at any decision period: planning the held move as a whole is what lets it
//! keep delivering when each action lasts five steps of 30 cm.

use crate::sim::consts::*;
use crate::sim::geometry::*;
use crate::sim::layout::Vec2i;
use crate::sim::rng::{RngKey, draw};
use crate::sim::rules::dynamics_step;
use crate::sim::rules::observe::goal_point;
use crate::sim::rules::propose_moves::move_words;
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryRef, World};
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::sync::{Arc, RwLock};

/// Grid cell side, cm.
const CELL: i32 = 50;

/// Extra cost of a grid step on a human's walkway. Humans wait for lifters, so a lifter
/// driving along a walkway holds up the human walking it; crossing one costs a few cells,
/// following it costs a detour.
const WALKWAY_COST: u32 = 1;

/// Steps without getting closer to the goal before backing off (2 s).
const STUCK_AFTER_STEPS: u32 = 20;
/// Steps of random moves when backing off.
const BACK_OFF_STEPS: u32 = 10;

/// A distance field: grid cost to the goal from every cell (`u32::MAX`: unreachable).
type Field = Arc<Vec<u32>>;

/// Free space for a lifter centre, on a grid, and the cost of entering each cell.
pub struct NavGrid {
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    /// Cost of entering each cell: 1, more on walkways.
    cost: Vec<u32>,
}

impl NavGrid {
    pub fn new(s: &Scenario) -> Self {
        let p = &s.params;
        let nx = (p.floor_w / CELL) as usize;
        let ny = (p.floor_h / CELL) as usize;
        // Where a lifter's centre may be, with a little room to spare; a lifter between
        // cell centres reads the nearest free cell's distance (`NavGrid::distance`).
        let inflate = p.lifter_radius + CELL / 5;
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
        NavGrid { nx, ny, free, cost }
    }

    fn cell_of(&self, p: Vec2i) -> usize {
        let cx = (p.x / CELL).clamp(0, self.nx as i32 - 1) as usize;
        let cy = (p.y / CELL).clamp(0, self.ny as i32 - 1) as usize;
        cy * self.nx + cx
    }

    /// The distance to a field's goal from `p`: its cell's, or where that cell is not
    /// free (a lifter beside a box, its centre between cell centres), one step more than
    /// the nearest free cell around it.
    fn distance(&self, field: &[u32], p: Vec2i) -> u32 {
        let c = self.cell_of(p);
        if field[c] != u32::MAX {
            return field[c];
        }
        let (x, y) = ((c % self.nx) as i64, (c / self.nx) as i64);
        let mut best = u32::MAX;
        for (dx, dy) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && (nx as usize) < self.nx && (ny as usize) < self.ny {
                best = best.min(field[ny as usize * self.nx + nx as usize].saturating_add(1));
            }
        }
        best
    }

    fn centre_of(&self, i: usize) -> Vec2i {
        let (x, y) = centre(i % self.nx, i / self.nx);
        Vec2i { x, y }
    }

    /// Dijkstra outwards from the free cells that `is_goal` accepts, through free cells
    /// that `blocked` does not exclude: entering cell i costs `cost[i]`.
    fn field(&self, is_goal: impl Fn(Vec2i) -> bool, blocked: impl Fn(Vec2i) -> bool) -> Vec<u32> {
        let usable: Vec<bool> = (0..self.free.len()).map(|i| self.free[i] && !blocked(self.centre_of(i))).collect();
        let mut dist = vec![u32::MAX; self.free.len()];
        let mut open = BinaryHeap::new();
        for (i, &ok) in usable.iter().enumerate() {
            if ok && is_goal(self.centre_of(i)) {
                dist[i] = 0;
                open.push(Reverse((0u32, i)));
            }
        }
        while let Some(Reverse((d, i))) = open.pop() {
            if d > dist[i] {
                continue;
            }
            for j in neighbours4(i, self.nx, self.ny) {
                let c = d + self.cost[j];
                if usable[j] && c < dist[j] {
                    dist[j] = c;
                    open.push(Reverse((c, j)));
                }
            }
        }
        dist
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

/// Distance from `q` to the segment a–b, cm.
fn segment_distance(q: Vec2i, a: Vec2i, b: Vec2i) -> f32 {
    let (ux, uy) = ((b.x - a.x) as f32, (b.y - a.y) as f32);
    let (wx, wy) = ((q.x - a.x) as f32, (q.y - a.y) as f32);
    let len2 = ux * ux + uy * uy;
    let t = if len2 > 0.0 { ((wx * ux + wy * uy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (wx - t * ux, wy - t * uy);
    (ex * ex + ey * ey).sqrt()
}

/// Where a lifter heads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Goal {
    /// Any drop zone.
    Drop,
    /// Within `radius` of the point (x, y): a brick (pick reach) or the spawn point.
    Near { x: i32, y: i32, radius: i32 },
}

/// Distance fields by goal, for one set of failed lifters (which block the cells around
/// them until they are repaired).
#[derive(Default)]
struct Fields {
    failed: Vec<Vec2i>,
    by_goal: HashMap<Goal, Field>,
}

impl Fields {
    fn get(&mut self, s: &Scenario, grid: &NavGrid, goal: Goal) -> Field {
        if let Some(f) = self.by_goal.get(&goal) {
            return f.clone();
        }
        // A failed lifter is a disc no lifter may enter; the brick it dropped lies under it
        // and is picked from beside it, which the goal's radius (reach + half a cell)
        // leaves room for.
        let keep_out = 2 * s.params.lifter_radius + CELL / 4;
        let blocked = |c: Vec2i| self.failed.iter().any(|&q| circles_overlap(c, q, keep_out));
        let field = Arc::new(match goal {
            Goal::Drop => grid.field(
                |c| {
                    s.trucks
                        .iter()
                        .any(|t| c.x >= t.zone_x0 && c.x <= t.zone_x1 && c.y >= t.zone_y0 && c.y <= t.zone_y1)
                },
                blocked,
            ),
            Goal::Near { x, y, radius } => grid.field(|c| dist2(c, Vec2i { x, y }) <= radius * radius, blocked),
        });
        self.by_goal.insert(goal, field.clone());
        field
    }
}

/// What one lifter remembers between decisions.
#[derive(Clone, Copy, Debug, Default)]
struct Memory {
    /// The move it holds now.
    last: u32,
    /// The goal it heads for, and the least distance to it so far.
    goal: Option<Goal>,
    best: u32,
    /// Decisions since `best` last improved, and random moves still to make.
    still: u32,
    back_off: u32,
}

/// The scripted policy for F factories.
pub struct Demonstrator {
    grid: Arc<NavGrid>,
    /// Fields with no lifter failed, shared by every factory.
    shared: RwLock<Fields>,
    /// Per factory: fields around its failed lifters, while it has any.
    local: Vec<Fields>,
    memory: Vec<Memory>,
    lifters: usize,
}

/// A factory being decided: the state now, a scratch copy to try moves in, the moves.
struct Lookahead<'a> {
    s: &'a Scenario,
    now: &'a World,
    scratch: World,
    moves: Vec<u32>,
}

/// What a held move would do for one lifter over the decision.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    collided: bool,
    /// 0: delivered a brick, 1: picked one, 2: neither.
    achieved: u8,
    /// Distance left to the goal it will then have.
    left: u32,
}

impl Outcome {
    /// The order moves rank in, best first. Normally: no collision, then a pick or a
    /// delivery, then the least distance left. Backing off: a pick or a delivery, worth
    /// a collision (a brick dropped under a failed lifter is picked only from right beside
    /// it, which a held move seldom stops at without touching it), then any safe move.
    fn rank(self, backing_off: bool) -> (u8, u8, u32) {
        if backing_off {
            (self.achieved, self.collided as u8, 0)
        } else {
            (self.collided as u8, self.achieved, self.left)
        }
    }
}

impl Lookahead<'_> {
    /// Runs the decision with lifter `i` holding `a`, everyone else holding `moves`.
    fn try_move(&mut self, i: usize, a: u32) -> FactoryRef<'_> {
        self.moves[i] = a;
        self.scratch.copy_from(self.now);
        let words = self.scratch.dims.action_words;
        for (out, &m) in self.scratch.actions.chunks_exact_mut(words).zip(&self.moves) {
            move_words(&self.s.params, m, out);
        }
        let s = self.s;
        self.scratch.with_factory(0, |mut w| {
            for _ in 0..s.params.decision_period {
                dynamics_step(s, &mut w);
            }
        });
        self.scratch.factory(0)
    }
}

impl Demonstrator {
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let n = s.lifters();
        Demonstrator {
            grid: Arc::new(NavGrid::new(s)),
            shared: RwLock::new(Fields::default()),
            local: (0..factories).map(|_| Fields::default()).collect(),
            memory: vec![Memory::default(); factories * n],
            lifters: n,
        }
    }

    /// Chooses every lifter's discrete move from the full state, to be held for the
    /// scenario's decision period.
    pub fn act(&mut self, s: &Scenario, w: &World, actions: &mut [u32]) {
        let n = self.lifters;
        let (grid, shared) = (&self.grid, &self.shared);
        let per_factory = self.memory.par_chunks_mut(n).zip(actions.par_chunks_mut(n)).zip(self.local.par_iter_mut());
        per_factory.enumerate().for_each(|(f, ((mem, out), local))| {
            let now = w.one(f);
            let failed: Vec<Vec2i> = (0..n).filter(|&j| now.health[j].active == 0).map(|j| now.pos[j]).collect();
            if local.failed != failed {
                *local = Fields { failed, by_goal: HashMap::new() };
            }
            let mut look =
                Lookahead { s, scratch: now.clone(), moves: mem.iter().map(|m| m.last).collect(), now: &now };
            for i in 0..n {
                let field = |goal: Goal| -> Field {
                    if !local.failed.is_empty() {
                        return local.get(s, grid, goal);
                    }
                    if let Some(f) = shared.read().unwrap_or_else(|p| p.into_inner()).by_goal.get(&goal) {
                        return f.clone();
                    }
                    shared.write().unwrap_or_else(|p| p.into_inner()).get(s, grid, goal)
                };
                out[i] = decide(&mut look, grid, field, i, &mut mem[i]);
                mem[i].last = out[i];
                look.moves[i] = out[i];
            }
        });
    }
}

/// Lifter `i`'s goal in factory state `w`.
fn goal_of(s: &Scenario, w: &FactoryRef, i: usize) -> Goal {
    let p = &s.params;
    if w.cargo[i] != NONE {
        return Goal::Drop;
    }
    match goal_point(s, w.pos, w.cargo, w.bricks, w.owner, i) {
        Some(brick) => Goal::Near { x: brick.x, y: brick.y, radius: p.lifter_radius + p.pick_reach + CELL / 2 },
        None => Goal::Near { x: s.spawns[i].x, y: s.spawns[i].y, radius: 2 * CELL },
    }
}

fn decide(look: &mut Lookahead, grid: &NavGrid, mut field: impl FnMut(Goal) -> Field, i: usize, m: &mut Memory) -> u32 {
    let s = look.s;
    let p = &s.params;
    let world: &World = look.now;
    let now = world.factory(0);
    if now.health[i].active == 0 {
        m.goal = None;
        return m.last;
    }
    let goal = goal_of(s, &now, i);
    let d = grid.distance(&field(goal), now.pos[i]);
    if m.goal != Some(goal) || d < m.best {
        (m.goal, m.best, m.still) = (Some(goal), d, 0);
    } else {
        m.still += 1;
    }
    let decisions = |steps: u32| steps.div_ceil(p.decision_period);
    if m.still >= decisions(STUCK_AFTER_STEPS) && m.back_off == 0 {
        (m.back_off, m.still) = (decisions(BACK_OFF_STEPS), 0);
    }
    let moves = 4 + p.stay_action;
    let rnd = draw(RngKey {
        seed: p.seed ^ 0x5eed,
        factory: now.f,
        episode: now.clock.episode,
        step: now.clock.step,
        stream: STREAM_TEST,
        item: i as u32,
    });
    let mut best: Option<((u8, u8, u32), u32)> = None;
    for k in 0..moves {
        // Ties go to the earlier candidate: the order rotates with the RNG, so an idle
        // lifter with only the four moves steps back and forth rather than drifting.
        let a = (rnd + k) % moves;
        let after = look.try_move(i, a);
        let collided = collisions(&after, i) != collisions(&now, i);
        let achieved = if after.totals[i].drops > now.totals[i].drops {
            0
        } else if after.totals[i].picks > now.totals[i].picks {
            1
        } else {
            2
        };
        let then = if achieved == 2 { goal } else { goal_of(s, &after, i) };
        let left = grid.distance(&field(then), after.pos[i]);
        let key = Outcome { collided, achieved, left }.rank(m.back_off > 0);
        if best.is_none_or(|(b, _)| key < b) {
            best = Some((key, a));
        }
    }
    m.back_off = m.back_off.saturating_sub(1);
    best.map_or(m.last, |(_, a)| a)
}

/// Lifter `i`'s collisions so far, all kinds together.
fn collisions(w: &FactoryRef, i: usize) -> u32 {
    let t = w.totals[i];
    t.wall + t.obstacle + t.machine + t.truck + t.human + t.lifter
}
