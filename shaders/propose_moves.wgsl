// Every active lifter proposes its next position from its action; a failed one stays.
// One thread per (factory, lifter).

// propose_moves::action_delta: whole centimetres; WGSL's round() is round-half-to-even, as
// Rust's round_ties_even.
fn action_delta(i: u32) -> vec2<i32> {
    let s = params.lifter_speed;
    if (params.continuous != 0u) {
        let qx = i32(round(clamp(bitcast<f32>(actions[2u * i]), -1.0, 1.0) * f32(s)));
        let qy = i32(round(clamp(bitcast<f32>(actions[2u * i + 1u]), -1.0, 1.0) * f32(s)));
        return vec2<i32>(qx, qy);
    }
    switch actions[i] {
        case ACTION_FORWARD: { return vec2<i32>(0, s); }
        case ACTION_BACKWARD: { return vec2<i32>(0, -s); }
        case ACTION_LEFT: { return vec2<i32>(-s, 0); }
        case ACTION_RIGHT: { return vec2<i32>(s, 0); }
        default: { return vec2<i32>(0, 0); }
    }
}

fn propose_moves_at(f: u32, i: u32, id: u32) {
    var d = vec2<i32>(0, 0);
    if (health[id].active_ != 0u) {
        d = action_delta(id);
    }
    let p = pos[id];
    proposal[id] = Vec2i(p.x + d.x, p.y + d.y);
}
