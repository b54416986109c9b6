// A proposal is rejected when the new circle would overlap a wall, a box, a truck, a
// moving machine, a human, or another lifter's old or proposed position; the reasons go
// into `blocked` as a HIT_* mask. One thread per (factory, lifter).

fn resolve_moves_at(f: u32, i: u32, id: u32) {
    let n = params.lifters;
    let q = proposal[id];
    if (same_point(q, pos[id])) {
        blocked[id] = 0u;
        return;
    }
    let r = params.lifter_radius;
    var hit = 0u;
    if (outside_walls(q, r, params.floor_w, params.floor_h)) {
        hit |= HIT_WALL;
    }
    // The static solids near q (resolve_moves::solid_hits): boxes, then trucks.
    let c = grid_cell(move_grid_at(0), move_grid_at(1), q.x, q.y);
    for (var e = move_grid_at(c); e < move_grid_at(c + 1u); e++) {
        let id = move_grid_at(e);
        if (circle_overlaps_rect(q.x, q.y, r, solid_rect(id))) {
            hit |= select(HIT_TRUCK, HIT_OBSTACLE, id < params.boxes);
        }
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        if (circle_overlaps_rect(q.x, q.y, r, machine_box(machines_at(m), shuttle[f * ms + m].offset))) {
            hit |= HIT_MACHINE;
            break;
        }
    }
    // Humans and lifters by x first: most are farther than the radii along x alone, and
    // then their y is not loaded (on lavapipe each word loaded is what costs, docs/gpu.md).
    let hs = stride_human();
    let rh = r + params.human_radius;
    for (var h = 0u; h < params.humans; h++) {
        let x = human_pos[f * hs + h].x;
        if (abs(x - q.x) < rh && circles_overlap(q, Vec2i(x, human_pos[f * hs + h].y), rh)) {
            hit |= HIT_HUMAN;
            break;
        }
    }
    for (var j = 0u; j < n; j++) {
        if (j == i) {
            continue;
        }
        let k = f * n + j;
        let old_x = pos[k].x;
        var near = abs(old_x - q.x) < 2 * r && circles_overlap(q, Vec2i(old_x, pos[k].y), 2 * r);
        if (!near) {
            let new_x = proposal[k].x;
            near = abs(new_x - q.x) < 2 * r && circles_overlap(q, Vec2i(new_x, proposal[k].y), 2 * r);
        }
        if (near) {
            hit |= HIT_LIFTER;
            break;
        }
    }
    blocked[id] = hit;
}
