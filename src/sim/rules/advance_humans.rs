//! Humans walk their loops, pause at random on reaching a waypoint, and wait when they
//! would newly touch a lifter (old positions) or a machine (new positions); one that has
//! waited `yield_patience` steps turns back towards the waypoint it came from, so that no
//! lifter stays cornered by it.

use super::{Phase, Spec, Threads, key};
use crate::sim::consts::STREAM_HUMAN_PAUSE;
use crate::sim::geometry::{circle_overlaps_rect, circles_overlap, isqrt, machine_box};
use crate::sim::layout::{Vec2i, Walk};
use crate::sim::rng::draw;
use crate::sim::scenario::{Scenario, SceneArray as S};
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Human,
    phase: Phase::Dynamics,
    bindings: &[
        S::Routes.read(),
        S::Waypoints.read(),
        S::Machines.read(),
        F::Shuttle.read(),
        F::Pos.read(),
        F::Clock.read(),
        F::HumanPos.own(),
        F::Walk.own(),
    ],
};

pub fn advance_humans(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    for h in 0..s.routes.len() {
        let walk = w.walk[h];
        if walk.pause > 0 {
            w.walk[h].pause = walk.pause - 1;
            continue;
        }
        let machines = s.machines.iter().zip(w.shuttle.iter()).map(|(path, sh)| machine_box(path, sh.offset));
        let route = s.routes[h];
        let Some((next, arrived)) = human_move(s, h, w.human_pos[h], walk, w.pos, machines) else {
            w.walk[h] = if walk.waited + 1 >= p.yield_patience {
                // Back the way it came: to the previous waypoint, or the one before when it
                // stands on that one already.
                let back = |k: u32| (walk.target + route.count - k) % route.count;
                let here = w.human_pos[h];
                let target = if s.waypoints[(route.first + back(1)) as usize] == here { back(2) } else { back(1) };
                Walk { target, pause: 0, waited: 0 }
            } else {
                Walk { waited: walk.waited + 1, ..walk }
            };
            continue;
        };
        w.human_pos[h] = next;
        w.walk[h].waited = 0;
        if arrived {
            let mut walk = Walk { target: (walk.target + 1) % route.count, pause: 0, waited: 0 };
            if draw(key(s, w, STREAM_HUMAN_PAUSE, 2 * h as u32)) < p.human_pause_threshold {
                let span = p.human_pause_max - p.human_pause_min + 1;
                walk.pause = p.human_pause_min + draw(key(s, w, STREAM_HUMAN_PAUSE, 2 * h as u32 + 1)) % span;
            }
            w.walk[h] = walk;
        }
    }
}

/// Human `h`'s step from `here` towards its waypoint when it is not pausing: the new
/// position and whether it arrived, or `None` when it would newly touch a lifter or one
/// of the `machines` boxes and waits. (The demonstrator predicts humans with it.)
pub fn human_move(
    s: &Scenario,
    h: usize,
    here: Vec2i,
    walk: Walk,
    lifters: &[Vec2i],
    mut machines: impl Iterator<Item = (i32, i32, i32, i32)>,
) -> Option<(Vec2i, bool)> {
    let p = &s.params;
    let route = s.routes[h];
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
    let hits_lifter = lifters.iter().any(|&l| circles_overlap(next, l, rl) && !circles_overlap(here, l, rl));
    let hr = p.human_radius;
    let mut hits_machine = || {
        machines.any(|(x0, y0, x1, y1)| {
            circle_overlaps_rect(next.x, next.y, hr, x0, y0, x1, y1) && !circle_overlaps_rect(here.x, here.y, hr, x0, y0, x1, y1)
        })
    };
    if hits_lifter || hits_machine() { None } else { Some((next, arrived)) }
}
