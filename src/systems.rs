//! The rules of the factory (DESIGN §2.4–2.8), one system per concern. Each function is
//! the CPU twin of the WGSL kernel of the same name in `shaders/`, and works on one
//! factory. Within a system every entity reads only the state that the previous systems
//! wrote and writes only its own entries, so a GPU thread per entity computes the same
//! thing as this loop, in any order.
//!
//! One step, in order:
//! `advance_machines`, `advance_humans`, `propose_moves`, `resolve_moves`,
//! `commit_moves`, `choose_picks`, `resolve_picks`, `drop_bricks`, `apply_faults`,
//! `advance_clock` (collection bonus, episode end and auto-reset), `assign_owners`,
//! `assign_partitions`, `observe`, `cast_rays`.

use crate::consts::*;
use crate::geometry::*;
use crate::layout::*;
use crate::partition;
use crate::rng::{RngKey, draw};
use crate::scenario::Scenario;
use crate::world::FactoryMut;

fn key(s: &Scenario, w: &FactoryMut, stream: u32, item: u32) -> RngKey {
    RngKey { seed: s.params.seed, factory: w.f, episode: w.clock.episode, step: w.clock.step, stream, item }
}

/// Where moving machine `m`'s box is when it is `offset` cm along its lane.
#[inline]
pub fn machine_box(p: &MachinePath, offset: i32) -> (i32, i32, i32, i32) {
    let x = p.ax + (p.bx - p.ax).signum() * offset;
    let y = p.ay + (p.by - p.ay).signum() * offset;
    (x, y, x + p.w, y + p.h)
}

/// Whether a moving box would newly overlap a circle: overlapping at `next` but not at
/// `now`. Movers only yield to what they would newly touch, so two movers that overlap
/// at a reset can still separate.
#[inline]
fn newly_overlaps(now: (i32, i32, i32, i32), next: (i32, i32, i32, i32), c: Vec2i, r: i32) -> bool {
    circle_overlaps_rect(c.x, c.y, r, next.0, next.1, next.2, next.3)
        && !circle_overlaps_rect(c.x, c.y, r, now.0, now.1, now.2, now.3)
}

/// 1a. Moving machines advance along their lanes, or wait when they would newly touch a
/// lifter or a human (old positions).
pub fn advance_machines(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for (m, path) in s.machines.iter().enumerate() {
        let sh = w.shuttle[m];
        let mut next = sh.offset + sh.dir * path.speed;
        let mut dir = sh.dir;
        if next >= path.length {
            next = path.length;
            dir = -1;
        }
        if next <= 0 {
            next = 0;
            dir = 1;
        }
        let now = machine_box(path, sh.offset);
        let then = machine_box(path, next);
        let blocked = w.pos.iter().any(|&l| newly_overlaps(now, then, l, p.lifter_radius))
            || w.human_pos.iter().any(|&h| newly_overlaps(now, then, h, p.human_radius));
        if !blocked {
            w.shuttle[m] = Shuttle { offset: next, dir };
        }
    }
}

/// 1b. Humans walk their loops, pause at random on reaching a waypoint, and wait when
/// they would newly touch a lifter (old positions) or a machine (new positions).
pub fn advance_humans(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for (h, route) in s.routes.iter().enumerate() {
        let walk = w.walk[h];
        if walk.pause > 0 {
            w.walk[h].pause = walk.pause - 1;
            continue;
        }
        let here = w.human_pos[h];
        let goal = s.waypoints[(route.first + walk.target) as usize];
        let (dx, dy) = (goal.x - here.x, goal.y - here.y);
        let dist = isqrt(dx * dx + dy * dy);
        let arrived = dist <= p.human_speed;
        let next = if arrived {
            goal
        } else {
            Vec2i { x: here.x + dx * p.human_speed / dist, y: here.y + dy * p.human_speed / dist }
        };
        let rl = p.human_radius + p.lifter_radius;
        let hits_lifter = w.pos.iter().any(|&l| circles_overlap(next, l, rl) && !circles_overlap(here, l, rl));
        let hits_machine = s.machines.iter().zip(w.shuttle.iter()).any(|(path, sh)| {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            circle_overlaps_rect(next.x, next.y, p.human_radius, x0, y0, x1, y1)
                && !circle_overlaps_rect(here.x, here.y, p.human_radius, x0, y0, x1, y1)
        });
        if hits_lifter || hits_machine {
            continue;
        }
        w.human_pos[h] = next;
        if arrived {
            let mut walk = Walk { target: (walk.target + 1) % route.count, pause: 0 };
            if draw(key(s, w, STREAM_HUMAN_PAUSE, 2 * h as u32)) < p.human_pause_threshold {
                let span = p.human_pause_max - p.human_pause_min + 1;
                walk.pause = p.human_pause_min + draw(key(s, w, STREAM_HUMAN_PAUSE, 2 * h as u32 + 1)) % span;
            }
            w.walk[h] = walk;
        }
    }
}

/// The displacement an action asks for, in whole centimetres.
#[inline]
pub fn action_delta(p: &Params, words: &[u32]) -> Vec2i {
    let s = p.lifter_speed;
    if p.continuous != 0 {
        let q = |bits: u32| (f32::from_bits(bits).clamp(-1.0, 1.0) * s as f32).round_ties_even() as i32;
        Vec2i { x: q(words[0]), y: q(words[1]) }
    } else {
        match words[0] {
            ACTION_FORWARD => Vec2i { x: 0, y: s },
            ACTION_BACKWARD => Vec2i { x: 0, y: -s },
            ACTION_LEFT => Vec2i { x: -s, y: 0 },
            ACTION_RIGHT => Vec2i { x: s, y: 0 },
            _ => Vec2i { x: 0, y: 0 },
        }
    }
}

/// 2. Every active lifter proposes its next position; a failed one stays.
pub fn propose_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let words = if p.continuous != 0 { 2 } else { 1 };
    for i in 0..w.pos.len() {
        let d = if w.health[i].active != 0 { action_delta(p, &w.actions[i * words..(i + 1) * words]) } else { Vec2i::default() };
        w.proposal[i] = Vec2i { x: w.pos[i].x + d.x, y: w.pos[i].y + d.y };
    }
}

/// 3. A proposal is rejected when the new circle would overlap a wall, a box, a truck, a
/// moving machine, a human, or another lifter's old or proposed position. The reasons
/// go into `blocked` as a `HIT_*` mask.
pub fn resolve_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let r = p.lifter_radius;
    for i in 0..w.pos.len() {
        let q = w.proposal[i];
        if q == w.pos[i] {
            w.blocked[i] = 0;
            continue;
        }
        let mut hit = 0;
        if q.x < r || q.y < r || q.x > p.floor_w - r || q.y > p.floor_h - r {
            hit |= HIT_WALL;
        }
        hit |= solid_hits(s, q, r);
        if s.machines.iter().zip(w.shuttle.iter()).any(|(path, sh)| {
            let (x0, y0, x1, y1) = machine_box(path, sh.offset);
            circle_overlaps_rect(q.x, q.y, r, x0, y0, x1, y1)
        }) {
            hit |= HIT_MACHINE;
        }
        if w.human_pos.iter().any(|&h| circles_overlap(q, h, r + p.human_radius)) {
            hit |= HIT_HUMAN;
        }
        let lifters = w.pos.iter().zip(w.proposal.iter()).enumerate();
        if lifters.filter(|&(j, _)| j != i).any(|(_, (&old, &new))| circles_overlap(q, old, 2 * r) || circles_overlap(q, new, 2 * r)) {
            hit |= HIT_LIFTER;
        }
        w.blocked[i] = hit;
    }
}

/// `HIT_OBSTACLE` and `HIT_TRUCK` bits for a lifter-sized circle at `q`: static boxes and
/// truck bodies it would overlap (looked up in the scenario's broad-phase grid).
#[inline]
pub fn solid_hits(s: &Scenario, q: Vec2i, r: i32) -> u32 {
    let nb = s.boxes.len() as u32;
    let mut hit = 0;
    for &id in s.move_grid.near(q.x, q.y) {
        if id < nb {
            if circle_overlaps_box(q.x, q.y, r, &s.boxes[id as usize]) {
                hit |= HIT_OBSTACLE;
            }
        } else {
            let t = &s.trucks[(id - nb) as usize];
            if circle_overlaps_rect(q.x, q.y, r, t.x0, t.y0, t.x1, t.y1) {
                hit |= HIT_TRUCK;
            }
        }
    }
    hit
}

/// The reward for a `HIT_*` mask: one penalty per kind of thing hit (a moving machine
/// costs the obstacle penalty), so rewards can be recomputed exactly from the counters.
#[inline]
pub fn collision_reward(p: &Params, hit: u32) -> f32 {
    let table = [
        (HIT_WALL, p.reward_wall),
        (HIT_OBSTACLE, p.reward_obstacle),
        (HIT_MACHINE, p.reward_obstacle),
        (HIT_TRUCK, p.reward_truck),
        (HIT_HUMAN, p.reward_human),
        (HIT_LIFTER, p.reward_lifter),
    ];
    let mut r = 0.0f32;
    for (bit, reward) in table {
        if hit & bit != 0 {
            r += reward;
        }
    }
    r
}

/// 3b. Accepted proposals become positions; every lifter's step events, collision
/// counters and reward start here.
pub fn commit_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let hit = w.blocked[i];
        let q = w.proposal[i];
        if hit == 0 {
            w.vel[i] = Vec2i { x: q.x - w.pos[i].x, y: q.y - w.pos[i].y };
            w.pos[i] = q;
        } else {
            w.vel[i] = Vec2i::default();
        }
        w.events[i] = StepEvents { collisions: hit, picked: 0, dropped: 0, bonus: 0 };
        w.reward[i] = collision_reward(p, hit);
        let t = &mut w.totals[i];
        t.wall += (hit & HIT_WALL != 0) as u32;
        t.obstacle += (hit & HIT_OBSTACLE != 0) as u32;
        t.machine += (hit & HIT_MACHINE != 0) as u32;
        t.truck += (hit & HIT_TRUCK != 0) as u32;
        t.human += (hit & HIT_HUMAN != 0) as u32;
        t.lifter += (hit & HIT_LIFTER != 0) as u32;
    }
}

/// The active lifter nearest to `at` (exact squared distance, ties to the lower index),
/// or `NONE` when no lifter is active: the owner of a brick there (DESIGN §2.6).
#[inline]
pub fn nearest_active(pos: &[Vec2i], health: &[Health], at: Vec2i) -> i32 {
    let mut best = NONE;
    let mut best_d = i32::MAX;
    for (j, (&l, h)) in pos.iter().zip(health.iter()).enumerate() {
        let d = dist2(l, at);
        if h.active != 0 && d < best_d {
            best = j as i32;
            best_d = d;
        }
    }
    best
}

/// 4a. Every empty active lifter chooses the lowest-index floor brick within reach that
/// lies in its own partition (any brick within reach when partitions are off).
pub fn choose_picks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let reach = p.lifter_radius + p.pick_reach;
    for i in 0..w.pos.len() {
        w.candidate[i] = NONE;
        if w.health[i].active == 0 || w.cargo[i] != NONE {
            continue;
        }
        let me = w.pos[i];
        for (b, brick) in w.bricks.iter().enumerate() {
            let at = Vec2i { x: brick.x, y: brick.y };
            if brick.holder == BRICK_ON_FLOOR
                && (at.x - me.x).abs() <= reach
                && (at.y - me.y).abs() <= reach
                && dist2(me, at) <= reach * reach
                && (p.partitions == 0 || nearest_active(w.pos, w.health, at) == i as i32)
            {
                w.candidate[i] = b as i32;
                break;
            }
        }
    }
}

/// 4b. A lifter picks its candidate unless a lower-index lifter chose the same brick.
pub fn resolve_picks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let c = w.candidate[i];
        if c == NONE || w.candidate[..i].contains(&c) {
            continue;
        }
        w.cargo[i] = c;
        w.bricks[c as usize].holder = i as i32;
        w.events[i].picked = 1;
        w.reward[i] += p.reward_pick;
        w.totals[i].picks += 1;
    }
}

/// 5. A loaded active lifter whose centre is in a truck's drop zone delivers its brick.
pub fn drop_bricks(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for i in 0..w.pos.len() {
        let c = w.cargo[i];
        let l = w.pos[i];
        if c == NONE || w.health[i].active == 0 {
            continue;
        }
        let in_zone =
            s.trucks.iter().any(|t| l.x >= t.zone_x0 && l.x <= t.zone_x1 && l.y >= t.zone_y0 && l.y <= t.zone_y1);
        if in_zone {
            w.bricks[c as usize].holder = BRICK_DELIVERED;
            w.cargo[i] = NONE;
            w.events[i].dropped = 1;
            w.reward[i] += p.reward_drop;
            w.totals[i].drops += 1;
        }
    }
}

/// 6a. Scheduled and random failures, and repairs. A failing lifter's brick falls to the
/// floor where it stands.
pub fn apply_faults(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let step = w.clock.step;
    for i in 0..w.pos.len() {
        let h = w.health[i];
        if h.active == 0 {
            if h.repair_at != 0 && step >= h.repair_at {
                w.health[i] = Health { active: 1, repair_at: 0 };
            }
            continue;
        }
        let mut repair_after = 0;
        let mut fails = false;
        for f in &s.faults {
            if f.lifter == i as u32 && f.step == step {
                fails = true;
                repair_after = f.repair_after;
            }
        }
        if !fails && p.fault_threshold != 0 && draw(key(s, w, STREAM_FAULT, i as u32)) < p.fault_threshold {
            fails = true;
            repair_after = p.repair_steps;
        }
        if fails {
            w.health[i] = Health { active: 0, repair_at: if repair_after == 0 { 0 } else { step + repair_after } };
            w.vel[i] = Vec2i::default();
            let c = w.cargo[i];
            if c != NONE {
                w.bricks[c as usize] = Brick { x: w.pos[i].x, y: w.pos[i].y, holder: BRICK_ON_FLOOR };
                w.cargo[i] = NONE;
            }
        }
    }
}

/// Places a fresh collection of bricks on the stock slots, rotated by a random offset.
fn spawn_collection(s: &Scenario, w: &mut FactoryMut) {
    let slots = s.stock.len() as u32;
    let offset = draw(key(s, w, STREAM_RESET_BRICKS, 0)) % slots;
    for (b, brick) in w.bricks.iter_mut().enumerate() {
        let at = s.stock[((b as u32 + offset) % slots) as usize];
        *brick = Brick { x: at.x, y: at.y, holder: BRICK_ON_FLOOR };
    }
    w.stats.spawned += w.bricks.len() as u32;
}

/// Puts factory `w` at the start of episode `episode`: lifters at their jittered spawn
/// points, humans at random waypoints, machines at random places on their lanes, and a
/// fresh collection of bricks.
pub fn reset_factory(s: &Scenario, w: &mut FactoryMut, episode: u32) {
    let p = &s.params;
    *w.clock = Clock { step: 0, episode, collection_delivered: 0, done: w.clock.done };
    let j = p.spawn_jitter;
    for (i, spawn) in s.spawns.iter().enumerate() {
        let jx = draw(key(s, w, STREAM_RESET_LIFTER, 2 * i as u32)) % (2 * j as u32 + 1);
        let jy = draw(key(s, w, STREAM_RESET_LIFTER, 2 * i as u32 + 1)) % (2 * j as u32 + 1);
        w.pos[i] = Vec2i { x: spawn.x + jx as i32 - j, y: spawn.y + jy as i32 - j };
        w.vel[i] = Vec2i::default();
        w.cargo[i] = NONE;
        w.health[i] = Health { active: 1, repair_at: 0 };
    }
    for (h, route) in s.routes.iter().enumerate() {
        let start = draw(key(s, w, STREAM_RESET_HUMAN, h as u32)) % route.count;
        w.human_pos[h] = s.waypoints[(route.first + start) as usize];
        w.walk[h] = Walk { target: (start + 1) % route.count, pause: 0 };
    }
    for (m, path) in s.machines.iter().enumerate() {
        let r = draw(key(s, w, STREAM_RESET_MACHINE, m as u32));
        w.shuttle[m] = Shuttle { offset: (r >> 1) as i32 % (path.length + 1), dir: if r & 1 == 0 { 1 } else { -1 } };
    }
    spawn_collection(s, w);
}

/// 6b. The factory's clock: deliveries complete collections (bonus to every lifter and a
/// new collection), and the episode ends after `max_steps`, resetting the factory in place.
pub fn advance_clock(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let delivered: u32 = w.events.iter().map(|e| e.dropped).sum();
    w.clock.collection_delivered += delivered;
    w.stats.delivered += delivered;
    if w.clock.collection_delivered >= p.bricks {
        for (e, r) in w.events.iter_mut().zip(w.reward.iter_mut()) {
            e.bonus = 1;
            *r += p.reward_collection;
        }
        w.stats.collections += 1;
        w.clock.collection_delivered = 0;
        spawn_collection(s, w);
    }
    w.clock.step += 1;
    w.clock.done = (w.clock.step >= p.max_steps) as u32;
    if w.clock.done != 0 {
        let in_play = w.bricks.iter().filter(|b| b.holder != BRICK_DELIVERED).count() as u32;
        w.stats.retired += in_play;
        w.stats.episodes += 1;
        let next = w.clock.episode + 1;
        reset_factory(s, w, next);
    }
}

/// 7a. Every floor brick's owner: the nearest active lifter (`NONE` for bricks that are
/// carried or delivered).
pub fn assign_owners(_s: &Scenario, w: &mut FactoryMut) {
    for (b, brick) in w.bricks.iter().enumerate() {
        w.owner[b] = if brick.holder == BRICK_ON_FLOOR {
            nearest_active(w.pos, w.health, Vec2i { x: brick.x, y: brick.y })
        } else {
            NONE
        };
    }
}

/// 7b. Every lifter's neighbour slots and partition cell (see [`partition`]).
pub fn assign_partitions(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let k = p.neighbour_slots as usize;
    for i in 0..w.pos.len() {
        let slots = &mut w.neighbours[i * k..(i + 1) * k];
        partition::neighbour_slots(p, w.pos, w.health, i, slots);
        w.cells[i] = partition::cell_stats(p, w.pos, w.health, i);
    }
}

/// 8a. Every lifter's observation except the rays (DESIGN §2.8, `docs/observations.md`).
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
        o[0] = me.x as f32 / fw;
        o[1] = me.y as f32 / fh;
        o[2] = w.vel[i].x as f32 / speed;
        o[3] = w.vel[i].y as f32 / speed;
        o[4] = (w.cargo[i] != NONE) as u32 as f32;
        o[5] = w.health[i].active as f32;
        let goal = goal_point(s, w.pos, w.cargo, w.bricks, w.owner, i);
        let g = OBS_GOAL as usize;
        match goal {
            Some(t) => {
                let (dx, dy) = (t.x - me.x, t.y - me.y);
                let dist = ((dx * dx + dy * dy) as f32).sqrt();
                let (ux, uy) = if dist > 0.0 { (dx as f32 / dist, dy as f32 / dist) } else { (0.0, 0.0) };
                o[g..g + 4].copy_from_slice(&[ux, uy, dist / scale, 0.0]);
            }
            None => o[g..g + 4].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]),
        }
        let c = OBS_CELL as usize;
        let cell = w.cells[i];
        let (cdx, cdy) = if cell.area > 0.0 { ((cell.cx - me.x as f32) / fw, (cell.cy - me.y as f32) / fh) } else { (0.0, 0.0) };
        o[c..c + 3].copy_from_slice(&[cdx, cdy, cell.area / (fw * fh)]);
        for slot in 0..k {
            let at = OBS_NEIGHBOURS as usize + slot * OBS_NEIGHBOUR_STRIDE as usize;
            let j = w.neighbours[i * k + slot];
            let v = if j == NONE {
                [0.0; 4]
            } else {
                let n = w.pos[j as usize];
                [(n.x - me.x) as f32 / fw, (n.y - me.y) as f32 / fh, (w.cargo[j as usize] != NONE) as u32 as f32, 1.0]
            };
            o[at..at + 4].copy_from_slice(&v);
        }
    }
}

/// Where lifter `i` should head: the nearest floor brick it owns (any floor brick with
/// partitions off) when empty, the nearest point of the nearest drop zone when loaded.
/// Exact squared distances; ties to the lower index.
pub fn goal_point(s: &Scenario, pos: &[Vec2i], cargo: &[i32], bricks: &[Brick], owner: &[i32], i: usize) -> Option<Vec2i> {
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
            let mine = s.params.partitions == 0 || owner[b] == i as i32;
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

/// 8b. Ray perception (ML-Agents' RayPerceptionSensor layout): per ray a one-hot of the
/// first thing hit, a miss flag and the hit fraction (see [`crate::rays`]).
pub fn cast_rays(s: &Scenario, w: &mut FactoryMut) {
    let mut hits = crate::rays::RayHits { dist: [0.0; MAX_RAYS as usize], tag: [0; MAX_RAYS as usize] };
    FLOOR_BRICKS.with_borrow_mut(|floor| {
        floor.clear();
        floor.extend(w.bricks.iter().filter(|b| b.holder == BRICK_ON_FLOOR).map(|b| Vec2i { x: b.x, y: b.y }));
        cast_rays_with(s, w, floor, &mut hits);
    });
}

thread_local! {
    /// Per-thread scratch for `cast_rays`, so that a step allocates nothing once warm.
    static FLOOR_BRICKS: std::cell::RefCell<Vec<Vec2i>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn cast_rays_with(s: &Scenario, w: &mut FactoryMut, floor_bricks: &[Vec2i], hits: &mut crate::rays::RayHits) {
    let d = s.params.obs_len as usize;
    let base = crate::rays::rays_offset(&s.params);
    let length = s.params.ray_length as f32;
    for i in 0..w.pos.len() {
        crate::rays::cast_all(s, w.pos, w.human_pos, w.shuttle, floor_bricks, i, hits);
        let out = &mut w.obs[i * d + base..(i + 1) * d];
        for (r, slot) in out.chunks_exact_mut(RAY_STRIDE as usize).enumerate() {
            slot.fill(0.0);
            if hits.tag[r] == crate::rays::NO_HIT {
                slot[RAY_TAGS as usize] = 1.0;
                slot[RAY_TAGS as usize + 1] = 1.0;
            } else {
                slot[hits.tag[r] as usize] = 1.0;
                slot[RAY_TAGS as usize + 1] = hits.dist[r] / length;
            }
        }
    }
}

/// One whole step of one factory, in the documented order.
pub fn step_factory(s: &Scenario, w: &mut FactoryMut) {
    advance_machines(s, w);
    advance_humans(s, w);
    propose_moves(s, w);
    resolve_moves(s, w);
    commit_moves(s, w);
    choose_picks(s, w);
    resolve_picks(s, w);
    drop_bricks(s, w);
    apply_faults(s, w);
    advance_clock(s, w);
    observe_factory(s, w);
}

/// The systems that derive the observations from the state.
pub fn observe_factory(s: &Scenario, w: &mut FactoryMut) {
    assign_owners(s, w);
    assign_partitions(s, w);
    observe(s, w);
    cast_rays(s, w);
}
