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

// The discs the four moves sweep during the decision, as boxes of their centres.
struct Sweeps {
    forward: vec4<i32>,
    backward: vec4<i32>,
    left: vec4<i32>,
    right: vec4<i32>,
}

// Where move `d`, held for the decision, ends.
fn move_end(start: Vec2i, d: vec2<i32>) -> Vec2i {
    let reach = i32(params.decision_period);
    return Vec2i(start.x + reach * d.x, start.y + reach * d.y);
}

fn sweep(start: Vec2i, to: Vec2i) -> vec4<i32> {
    return vec4<i32>(min(start.x, to.x), min(start.y, to.y), max(start.x, to.x), max(start.y, to.y));
}

// The moves whose sweep comes within `r` of box `b`, as action bits.
fn near_box(s: Sweeps, b: vec4<i32>, r: i32) -> u32 {
    let r2 = r * r;
    return select(0u, 1u << ACTION_FORWARD, dist2_box_box(s.forward, b) < r2)
        | select(0u, 1u << ACTION_BACKWARD, dist2_box_box(s.backward, b) < r2)
        | select(0u, 1u << ACTION_LEFT, dist2_box_box(s.left, b) < r2)
        | select(0u, 1u << ACTION_RIGHT, dist2_box_box(s.right, b) < r2);
}

// All four moves in one pass over the objects, so each is read once, not once a move.
fn mask_moves_at(f: u32, i: u32, id: u32) {
    if (health[id].active_ == 0u) {
        unsafe_moves[id] = 0u;
        return;
    }
    let v = params.lifter_speed;
    let r = params.lifter_radius;
    let start = pos[id];
    let forward = move_end(start, vec2<i32>(0, v));
    let backward = move_end(start, vec2<i32>(0, -v));
    let left = move_end(start, vec2<i32>(-v, 0));
    let right = move_end(start, vec2<i32>(v, 0));
    let s = Sweeps(sweep(start, forward), sweep(start, backward), sweep(start, left), sweep(start, right));
    let fw = params.floor_w;
    let fh = params.floor_h;
    var bits = select(0u, 1u << ACTION_FORWARD, outside_walls(forward, r, fw, fh))
        | select(0u, 1u << ACTION_BACKWARD, outside_walls(backward, r, fw, fh))
        | select(0u, 1u << ACTION_LEFT, outside_walls(left, r, fw, fh))
        | select(0u, 1u << ACTION_RIGHT, outside_walls(right, r, fw, fh));
    // Every static solid a move of this decision can reach (mask_moves.rs).
    let c = grid_cell(mask_grid_at(0), mask_grid_at(1), start.x, start.y);
    for (var e = mask_grid_at(c); e < mask_grid_at(c + 1u); e++) {
        bits |= near_box(s, solid_rect(mask_grid_at(e)), r);
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        bits |= near_box(s, machine_box(machines_at(m), shuttle[f * ms + m].offset), r);
    }
    // A human is a point within `r + human_radius` of the sweep: a box of zero size.
    let hs = stride_human();
    for (var h = 0u; h < params.humans; h++) {
        let q = human_pos[f * hs + h];
        bits |= near_box(s, vec4<i32>(q.x, q.y, q.x, q.y), r + params.human_radius);
    }
    unsafe_moves[id] = bits;
}
