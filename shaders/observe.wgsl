// Every lifter's observation except the rays (docs/architecture.md#observations): self, goal, partition
// cell and neighbour slots. One thread per (factory, lifter); it writes the elements
// before the first ray slot and nothing else.

// observe::goal_point: the nearest owned floor brick when empty, the nearest point of the
// nearest drop zone when loaded; (found, x, y).
fn goal_point(f: u32, i: u32) -> vec3<i32> {
    let me = pos[f * params.lifters + i];
    var found = 0;
    var best_d = 0;
    var best = vec2<i32>(0, 0);
    if (cargo[f * params.lifters + i] == NONE) {
        // Which bricks this lifter owns first, a word each, then the rest of a brick only
        // for those, in index order: a lifter owns a few of its factory's bricks, and on
        // lavapipe the words loaded are what costs (docs/gpu.md). `owner` names floor
        // bricks only, but the holder is tested again, so any state gives the CPU's answer.
        let first = f * params.bricks;
        let first_group = f * stride_brick_group();
        for (var base = 0u; base < params.bricks; base += 32u) {
            var mine = 0u;
            // A word of owners a group (OWNER_BITS a brick): a quarter of the loads.
            for (var k = 0u; k < 32u && base + k < params.bricks; k += BRICK_GROUP) {
                let word = owner[first_group + (base + k) / BRICK_GROUP];
                for (var q = 0u; q < BRICK_GROUP; q++) {
                    let owned = ((word >> (q * OWNER_BITS)) & OWNER_MASK) == i;
                    if (base + k + q < params.bricks && (params.partitions == 0u || owned)) {
                        mine |= 1u << (k + q);
                    }
                }
            }
            while (mine != 0u) {
                let brick = bricks[first + base + countTrailingZeros(mine)];
                mine &= mine - 1u;
                let d = dist2(me, Vec2i(brick.x, brick.y));
                if (brick.holder == BRICK_ON_FLOOR && (found == 0 || d < best_d)) {
                    found = 1;
                    best_d = d;
                    best = vec2<i32>(brick.x, brick.y);
                }
            }
        }
    } else {
        for (var k = 0u; k < params.trucks; k++) {
            let z = trucks_at(k);
            let t = Vec2i(clamp(me.x, z.zone_x0, z.zone_x1), clamp(me.y, z.zone_y0, z.zone_y1));
            let d = dist2(me, t);
            if (found == 0 || d < best_d) {
                found = 1;
                best_d = d;
                best = vec2<i32>(t.x, t.y);
            }
        }
    }
    return vec3<i32>(found, best.x, best.y);
}

fn as_flag(b: bool) -> f32 {
    return select(0.0, 1.0, b);
}

fn observe_at(f: u32, i: u32, id: u32) {
    let n = params.lifters;
    let o = id * params.obs_len;
    let k = params.neighbour_slots;
    let fw = f32(params.floor_w);
    let fh = f32(params.floor_h);
    let scale = f32(max(params.floor_w, params.floor_h));
    let speed = f32(params.lifter_speed);
    let me = pos[id];
    put_obs(o + 0u, f32(me.x) / fw);
    put_obs(o + 1u, f32(me.y) / fh);
    put_obs(o + 2u, f32(vel[id].x) / speed);
    put_obs(o + 3u, f32(vel[id].y) / speed);
    put_obs(o + 4u, as_flag(cargo[id] != NONE));
    put_obs(o + 5u, f32(health[id].active_));
    // One store a float, each its value by `select` (as observe_ray).
    let goal = goal_point(f, i);
    let found = goal.x != 0;
    let g = o + OBS_GOAL;
    let dx = goal.y - me.x;
    let dy = goal.z - me.y;
    let dist = sqrt(f32(dx * dx + dy * dy));
    var ux = 0.0;
    var uy = 0.0;
    if (found && dist > 0.0) {
        ux = f32(dx) / dist;
        uy = f32(dy) / dist;
    }
    put_obs(g, ux);
    put_obs(g + 1u, uy);
    put_obs(g + 2u, select(0.0, dist / scale, found));
    put_obs(g + 3u, select(1.0, 0.0, found));
    let cell = cells[id];
    var cdx = 0.0;
    var cdy = 0.0;
    if (cell.area > 0.0) {
        cdx = (cell.cx - f32(me.x)) / fw;
        cdy = (cell.cy - f32(me.y)) / fh;
    }
    let c = o + OBS_CELL;
    put_obs(c, cdx);
    put_obs(c + 1u, cdy);
    put_obs(c + 2u, cell.area / (fw * fh));
    let slots = f * stride_neighbour_slot() + i * k;
    for (var s = 0u; s < k; s++) {
        let at = o + OBS_NEIGHBOURS + s * OBS_NEIGHBOUR_STRIDE;
        let j = neighbours[slots + s];
        let taken = j != NONE;
        let q = f * n + u32(max(j, 0));
        let p = pos[q];
        put_obs(at, select(0.0, f32(p.x - me.x) / fw, taken));
        put_obs(at + 1u, select(0.0, f32(p.y - me.y) / fh, taken));
        put_obs(at + 2u, as_flag(taken && cargo[q] != NONE));
        put_obs(at + 3u, as_flag(taken));
    }
}
