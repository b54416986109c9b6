// The ray tests of src/sim/rules/cast_rays.rs (rays::*), shared by the two layouts of the
// `cast_rays` kernel: shaders/cast_rays.wgsl (a thread per lifter) and
// shaders/variants/cast_rays_per_ray.wgsl (a thread per ray), which bind `boxes` and `obs`.

const MISS: f32 = -1.0;

// rays::fmin / fmax: plain comparisons, so ±0 come out as on the CPU (WGSL's min and max
// may return either zero).
fn fmin(a: f32, b: f32) -> f32 {
    return select(b, a, a < b);
}

fn fmax(a: f32, b: f32) -> f32 {
    return select(b, a, a > b);
}

// rays::ray_box: distance to where the ray enters the box, 0 from inside, MISS otherwise.
// The two axes are written out: indexing a vector by a loop variable is slow on some
// drivers (lavapipe among them).
fn ray_box(o: vec2<f32>, dir: vec4<f32>, b: vec4<i32>) -> f32 {
    var enter = -FAR;
    var exit = FAR;
    if (dir.x == 0.0) {
        if (o.x < f32(b.x) || o.x > f32(b.z)) {
            return MISS;
        }
    } else {
        let t1 = (f32(b.x) - o.x) * dir.z;
        let t2 = (f32(b.z) - o.x) * dir.z;
        enter = fmax(enter, fmin(t1, t2));
        exit = fmin(exit, fmax(t1, t2));
    }
    if (dir.y == 0.0) {
        if (o.y < f32(b.y) || o.y > f32(b.w)) {
            return MISS;
        }
    } else {
        let t1 = (f32(b.y) - o.y) * dir.w;
        let t2 = (f32(b.w) - o.y) * dir.w;
        enter = fmax(enter, fmin(t1, t2));
        exit = fmin(exit, fmax(t1, t2));
    }
    if (exit < 0.0 || enter > exit) {
        return MISS;
    }
    // A comparison, as on the CPU, so that a hit at the origin is +0.0.
    return select(0.0, enter, enter > 0.0);
}

// rays::ray_circle, in the same integers: distance to a circle ahead of the origin, MISS
// otherwise.
fn ray_circle(o: Vec2i, dir: vec4<f32>, c: Vec2i, r: i32) -> f32 {
    let mx = o.x - c.x;
    let my = o.y - c.y;
    if (mx * mx + my * my < r * r) {
        return MISS;
    }
    let dx = i32(dir.x * f32(RAY_DIR_ONE));
    let dy = i32(dir.y * f32(RAY_DIR_ONE));
    let along = mx * dx + my * dy;
    let across = abs(mx * dy - my * dx);
    if (along > 0 || across > r * RAY_DIR_ONE) {
        return MISS;
    }
    let shift = RAY_DIR_BITS - RAY_DIST_BITS;
    let r_fixed = r * RAY_DIST_ONE;
    let a = across >> shift;
    let half_chord = i32(isqrt_u32(u32(r_fixed - a) * u32(r_fixed + a)));
    let s = ((-along) >> shift) - half_chord;
    return select(0.0, f32(s) * (1.0 / f32(RAY_DIST_ONE)), s > 0);
}

// rays::ray_walls.
fn ray_walls(o: vec2<f32>, dir: vec4<f32>) -> f32 {
    var s = FAR;
    if (dir.x > 0.0) {
        s = fmin(s, (f32(params.floor_w) - o.x) * dir.z);
    } else if (dir.x < 0.0) {
        s = fmin(s, (0.0 - o.x) * dir.z);
    }
    if (dir.y > 0.0) {
        s = fmin(s, (f32(params.floor_h) - o.y) * dir.w);
    } else if (dir.y < 0.0) {
        s = fmin(s, (0.0 - o.y) * dir.w);
    }
    return s;
}

// The update rule of rays::cast_all: a hit replaces the current one when strictly
// nearer, or when nothing was hit yet and it is within the ray.
fn replaces(hit: f32, d: f32, tag: u32) -> bool {
    return hit >= 0.0 && (hit < d || (tag == NO_HIT && hit <= d));
}

// cast_all's tag of static solid `id` of the ray grid (a box below params.boxes, a
// truck above): a heavy machine's box is a machine, any other box an obstacle.
fn solid_tag(id: u32) -> u32 {
    if (id < params.boxes) {
        return select(TAG_OBSTACLE, TAG_MACHINE, boxes_at(id).kind == BOX_HEAVY_MACHINE);
    }
    return TAG_TRUCK;
}

// cast_rays.rs's observation of ray k of lifter `id` (its index in the chunk): a one-hot
// of the tag and the hit fraction, or the miss flag and 1.
fn observe_ray(id: u32, k: u32, d: f32, tag: u32) {
    let slot = id * params.obs_len + OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * params.neighbour_slots + k * RAY_STRIDE;
    // One store a float, each its value by `select`: lavapipe stores a word in a loop
    // over its lanes, and runs both branches of an `if` whichever the lanes take.
    let miss = tag == NO_HIT;
    for (var e = 0u; e < RAY_TAGS; e++) {
        put_obs(slot + e, select(0.0, 1.0, e == tag));
    }
    put_obs(slot + RAY_TAGS, select(0.0, 1.0, miss));
    put_obs(slot + RAY_TAGS + 1u, select(d / f32(params.ray_length), 1.0, miss));
}
