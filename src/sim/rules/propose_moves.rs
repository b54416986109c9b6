//! Every active lifter proposes its next position from its action; a failed one stays.

use super::{Phase, Spec, Threads};
use crate::sim::consts::*;
use crate::sim::layout::{Params, Vec2i};
use crate::sim::scenario::Scenario;
use crate::sim::state::{FactoryMut, Field as F};

pub const SPEC: Spec = Spec {
    threads: Threads::Lifter,
    phase: Phase::Dynamics,
    bindings: &[F::Pos.read(), F::Health.read(), F::Actions.read(), F::Proposal.write()],
};

pub fn propose_moves(s: &Scenario, w: &mut FactoryMut) {
    let p = &s.params;
    let words = if p.continuous != 0 { 2 } else { 1 };
    for i in 0..w.pos.len() {
        let d = if w.health[i].active != 0 { action_delta(p, &w.actions[i * words..(i + 1) * words]) } else { Vec2i::default() };
        w.proposal[i] = Vec2i { x: w.pos[i].x + d.x, y: w.pos[i].y + d.y };
    }
}

/// The displacement an action asks for, in whole centimetres: a discrete move at full
/// speed, or a continuous velocity clamped to [-1, 1]² and rounded half to even.
#[inline]
pub fn action_delta(p: &Params, words: &[u32]) -> Vec2i {
    if p.continuous != 0 {
        let q = |bits: u32| (f32::from_bits(bits).clamp(-1.0, 1.0) * p.lifter_speed as f32).round_ties_even() as i32;
        Vec2i { x: q(words[0]), y: q(words[1]) }
    } else {
        move_delta(p, words[0])
    }
}

/// The action words that make a lifter of this scenario do discrete move `a`: the move's
/// index, or in a continuous-action scenario the unit velocity in its direction (f32 bits).
pub fn move_words(p: &Params, a: u32, out: &mut [u32]) {
    if p.continuous != 0 {
        let [vx, vy] = move_as_velocity(a);
        out[0] = vx.to_bits();
        out[1] = vy.to_bits();
    } else {
        out[0] = a;
    }
}

/// A discrete move as a continuous action: the same displacement at full speed.
pub fn move_as_velocity(a: u32) -> [f32; 2] {
    match a {
        ACTION_FORWARD => [0.0, 1.0],
        ACTION_BACKWARD => [0.0, -1.0],
        ACTION_LEFT => [-1.0, 0.0],
        ACTION_RIGHT => [1.0, 0.0],
        _ => [0.0, 0.0],
    }
}

/// The displacement of discrete move `a` at full speed (nothing for "stay"). A
/// continuous-action scenario moves the same way for the unit velocity in its direction.
#[inline]
pub fn move_delta(p: &Params, a: u32) -> Vec2i {
    let s = p.lifter_speed;
    match a {
        ACTION_FORWARD => Vec2i { x: 0, y: s },
        ACTION_BACKWARD => Vec2i { x: 0, y: -s },
        ACTION_LEFT => Vec2i { x: -s, y: 0 },
        ACTION_RIGHT => Vec2i { x: s, y: 0 },
        _ => Vec2i { x: 0, y: 0 },
    }
}
