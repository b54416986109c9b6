// Which discrete moves would run each lifter into something during the next decision
// (src/sim/rules/mask_moves.rs): bit a of unsafe_moves set when move a, held for the
// decision, sweeps the lifter's disc across a wall, into a static box or a truck, or into
// a moving machine or a human where they stand now. One thread per (factory, lifter).

// geometry::dist2_box_box; a segment is a box of zero width.
fn dist2_box_box(a: vec4<i32>, b: vec4<i32>) -> i32 {
    let dx = max(max(b.x - a.z, 0), a.x - b.z);
    let dy = max(max(b.y - a.w, 0), a.y - b.w);
    return dx * dx + dy * dy;
}

fn move_is_unsafe(f: u32, start: Vec2i, d: vec2<i32>) -> bool {
    let r = params.lifter_radius;
    let reach = i32(params.decision_period);
    let to = vec2<i32>(start.x + reach * d.x, start.y + reach * d.y);
    if (to.x < r || to.y < r || to.x > params.floor_w - r || to.y > params.floor_h - r) {
        return true;
    }
    let swept = vec4<i32>(min(start.x, to.x), min(start.y, to.y), max(start.x, to.x), max(start.y, to.y));
    // Every static solid a move of this decision can reach (mask_moves.rs).
    let c = grid_cell(mask_grid[0], mask_grid[1], start.x, start.y);
    for (var e = mask_grid[c]; e < mask_grid[c + 1u]; e++) {
        if (dist2_box_box(swept, solid_rect(mask_grid[e])) < r * r) {
            return true;
        }
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        if (dist2_box_box(swept, machine_box(machines[m], shuttle[f * ms + m].offset)) < r * r) {
            return true;
        }
    }
    let hs = stride_human();
    let rsum = r + params.human_radius;
    for (var h = 0u; h < params.humans; h++) {
        let q = human_pos[f * hs + h];
        if (dist2_point_box(q.x, q.y, swept.x, swept.y, swept.z, swept.w) < rsum * rsum) {
            return true;
        }
    }
    return false;
}

fn mask_moves_at(f: u32, i: u32, id: u32) {
    if (health[id].active_ == 0u) {
        unsafe_moves[id] = 0u;
        return;
    }
    let s = params.lifter_speed;
    let start = pos[id];
    var bits = 0u;
    bits |= select(0u, 1u << ACTION_FORWARD, move_is_unsafe(f, start, vec2<i32>(0, s)));
    bits |= select(0u, 1u << ACTION_BACKWARD, move_is_unsafe(f, start, vec2<i32>(0, -s)));
    bits |= select(0u, 1u << ACTION_LEFT, move_is_unsafe(f, start, vec2<i32>(-s, 0)));
    bits |= select(0u, 1u << ACTION_RIGHT, move_is_unsafe(f, start, vec2<i32>(s, 0)));
    unsafe_moves[id] = bits;
}
