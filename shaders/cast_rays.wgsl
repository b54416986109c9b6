// 8b. Ray perception (src/rays.rs): per ray a one-hot of the first thing hit, a miss flag
// and the hit fraction. One thread per (factory, lifter, ray). Every object is tested in
// the CPU's fixed order — walls, static boxes, trucks, moving machines, lifters, humans,
// bricks — behind the same integer range culls, and only a strictly nearer hit replaces
// an earlier one, so the CPU's angular culling (a pure speed-up there) changes nothing.

const MISS: f32 = -1.0;

// rays::ray_box: distance to where the ray enters the box, 0 from inside, MISS otherwise.
fn ray_box(o: vec2<f32>, dir: vec4<f32>, b: vec4<i32>) -> f32 {
    var enter = -FAR;
    var exit = FAR;
    let lo = vec2<f32>(f32(b.x), f32(b.y));
    let hi = vec2<f32>(f32(b.z), f32(b.w));
    let d = vec2<f32>(dir.x, dir.y);
    let inv = vec2<f32>(dir.z, dir.w);
    for (var axis = 0u; axis < 2u; axis++) {
        if (d[axis] == 0.0) {
            if (o[axis] < lo[axis] || o[axis] > hi[axis]) {
                return MISS;
            }
        } else {
            let t1 = (lo[axis] - o[axis]) * inv[axis];
            let t2 = (hi[axis] - o[axis]) * inv[axis];
            enter = max(enter, min(t1, t2));
            exit = min(exit, max(t1, t2));
        }
    }
    if (exit < 0.0 || enter > exit) {
        return MISS;
    }
    return max(enter, 0.0);
}

// rays::ray_circle: distance to a circle ahead of the origin, MISS otherwise.
fn ray_circle(o: Vec2i, dir: vec4<f32>, c: Vec2i, r: i32) -> f32 {
    let mx = o.x - c.x;
    let my = o.y - c.y;
    let b = f32(mx) * dir.x + f32(my) * dir.y;
    let cc = f32(mx * mx + my * my - r * r);
    let disc = b * b - cc;
    if (disc < 0.0) {
        return MISS;
    }
    let s = -b - sqrt(disc);
    if (s < 0.0) {
        return MISS;
    }
    return s;
}

// rays::ray_walls.
fn ray_walls(o: vec2<f32>, dir: vec4<f32>) -> f32 {
    var s = FAR;
    let size = vec2<f32>(f32(params.floor_w), f32(params.floor_h));
    let d = vec2<f32>(dir.x, dir.y);
    let inv = vec2<f32>(dir.z, dir.w);
    for (var axis = 0u; axis < 2u; axis++) {
        if (d[axis] > 0.0) {
            s = min(s, (size[axis] - o[axis]) * inv[axis]);
        } else if (d[axis] < 0.0) {
            s = min(s, (0.0 - o[axis]) * inv[axis]);
        }
    }
    return s;
}

// The update rule of rays::cast_all: a hit replaces the current one when strictly
// nearer, or when nothing was hit yet and it is within the ray.
fn replaces(hit: f32, d: f32, tag: u32) -> bool {
    return hit >= 0.0 && (hit < d || (tag == NO_HIT && hit <= d));
}

@compute @workgroup_size(WORKGROUP)
fn cast_rays(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let id = thread_index(wid, groups, lid);
    let n = params.lifters;
    let rays = params.rays;
    if (id >= chunk.factories * n * rays) {
        return;
    }
    let f = id / (n * rays);
    let i = (id / rays) % n;
    let k = id % rays;
    let me = f * n + i;
    let o = pos[me];
    let origin = vec2<f32>(f32(o.x), f32(o.y));
    let l = params.ray_length;
    let lf = f32(l);
    let dir = ray_dirs[k];
    let wall = ray_walls(origin, dir);
    var d = lf;
    var tag = NO_HIT;
    if (wall <= lf) {
        d = wall;
        tag = TAG_OBSTACLE;
    }
    for (var b = 0u; b < params.boxes; b++) {
        let x = boxes[b];
        let rect = vec4<i32>(x.x0, x.y0, x.x1, x.y1);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            let hit = ray_box(origin, dir, rect);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = select(TAG_OBSTACLE, TAG_MACHINE, x.kind == BOX_HEAVY_MACHINE);
            }
        }
    }
    for (var t = 0u; t < params.trucks; t++) {
        let x = trucks[t];
        let rect = vec4<i32>(x.x0, x.y0, x.x1, x.y1);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            let hit = ray_box(origin, dir, rect);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = TAG_TRUCK;
            }
        }
    }
    let ms = max(params.machines, 1u);
    for (var m = 0u; m < params.machines; m++) {
        let rect = machine_box(machines[m], shuttle[f * ms + m].offset);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            let hit = ray_box(origin, dir, rect);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = TAG_MACHINE;
            }
        }
    }
    let lr = params.lifter_radius;
    for (var j = 0u; j < n; j++) {
        if (j == i) {
            continue;
        }
        let c = pos[f * n + j];
        let dx = c.x - o.x;
        let dy = c.y - o.y;
        if (dx * dx + dy * dy <= (l + lr) * (l + lr)) {
            let hit = ray_circle(o, dir, c, lr);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = TAG_LIFTER;
            }
        }
    }
    let hr = params.human_radius;
    let hs = max(params.humans, 1u);
    for (var h = 0u; h < params.humans; h++) {
        let c = human_pos[f * hs + h];
        let dx = c.x - o.x;
        let dy = c.y - o.y;
        if (dx * dx + dy * dy <= (l + hr) * (l + hr)) {
            let hit = ray_circle(o, dir, c, hr);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = TAG_HUMAN;
            }
        }
    }
    let hb = params.brick_half;
    for (var b = 0u; b < params.bricks; b++) {
        let x = bricks[f * params.bricks + b];
        if (x.holder != BRICK_ON_FLOOR) {
            continue;
        }
        let rect = vec4<i32>(x.x - hb, x.y - hb, x.x + hb, x.y + hb);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            let hit = ray_box(origin, dir, rect);
            if (replaces(hit, d, tag)) {
                d = hit;
                tag = TAG_BRICK;
            }
        }
    }
    let slot = me * params.obs_len + OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * params.neighbour_slots + k * RAY_STRIDE;
    for (var e = 0u; e < RAY_STRIDE; e++) {
        obs[slot + e] = 0.0;
    }
    if (tag == NO_HIT) {
        obs[slot + RAY_TAGS] = 1.0;
        obs[slot + RAY_TAGS + 1u] = 1.0;
    } else {
        obs[slot + tag] = 1.0;
        obs[slot + RAY_TAGS + 1u] = d / lf;
    }
}
