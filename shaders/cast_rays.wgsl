// Ray perception (src/sim/rules/cast_rays.rs): per ray a one-hot of the first thing hit, a miss flag
// and the hit fraction. One thread per (factory, lifter), casting all its rays: each
// object is read and range-culled once per lifter instead of once per ray (on lavapipe,
// where storage reads dominate, a thread per ray was 4× slower). Objects are visited in
// the CPU's fixed order — walls, static boxes, trucks, moving machines, lifters, humans,
// bricks — behind the same integer range culls, each only for the rays that can reach
// it (the CPU's angular culling, `ray_range`), and only a strictly nearer hit replaces
// an earlier one. The angular cull is conservative by margins far above its float error,
// so a driver that rounds it differently still tests every ray that can hit.

// Per ray of this thread's lifter: distance to the first hit so far, and its tag.
var<private> ray_d: array<f32, SCENE_RAYS>;
var<private> ray_tag: array<u32, SCENE_RAYS>;

const PI: f32 = 3.14159265358979;
const FRAC_PI_2: f32 = 1.57079632679490;
const FRAC_PI_3: f32 = 1.04719755119660;
const TAU: f32 = 6.28318530717959;

// rays::atan2_approx: within 1e-5 rad, for the conservative cull only.
fn atan2_approx(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let a = min(ax, ay) / max(ax, ay);
    let s = a * a;
    var r = a * (0.999866 + s * (-0.3302995 + s * (0.180141 + s * (-0.085133 + s * 0.0208351))));
    if (ay > ax) {
        r = FRAC_PI_2 - r;
    }
    if (x < 0.0) {
        r = PI - r;
    }
    return select(r, -r, y < 0.0);
}

// rays::ray_range: the rays (first, count; wrapping) that can hit something inside the
// circle of radius `rho` around (dx, dy) from the origin.
fn ray_range(dx: f32, dy: f32, rho: f32) -> vec2<u32> {
    let rays = params.rays;
    let d2 = dx * dx + dy * dy;
    if (d2 <= (rho + 2.0) * (rho + 2.0)) {
        return vec2<u32>(0u, rays);
    }
    let d = sqrt(d2);
    let phi = atan2_approx(dy, dx);
    // asin(x) ≤ x · π/3 up to x = 1/2, x · π/2 beyond.
    let x = rho / d;
    let alpha = x * select(FRAC_PI_2, FRAC_PI_3, x <= 0.5) + 0.002;
    let per_radian = f32(rays) / TAU;
    let k0 = -i32(floor(-(phi - alpha) * per_radian));
    let k1 = i32(floor((phi + alpha) * per_radian));
    return vec2<u32>(wrap_ray(k0, rays), min(u32(max(k1 - k0 + 1, 0)), rays));
}

// k0.rem_euclid(n) (ray_range's first ray) without an integer division, which lavapipe
// runs lane by lane. phi lies within [-π, π] and alpha below π/2 + 0.002, so
// k0 = ceil((phi - alpha) · n / 2π) lies within [-0.75 n - 1, 0.5 n + 1]: k0 + 2n is in
// [0, 3n] for every n ≥ 1, and three conditional subtractions of n bring it into [0, n)
// (the third is needed only for n ≤ 2, where 2.5 n + 1 reaches 3n).
fn wrap_ray(k0: i32, n: u32) -> u32 {
    var k = u32(k0 + 2 * i32(n));
    k = select(k, k - n, k >= n);
    k = select(k, k - n, k >= n);
    return select(k, k - n, k >= n);
}

fn offer(k: u32, hit: f32, tag: u32) {
    if (replaces(hit, ray_d[k], ray_tag[k])) {
        ray_d[k] = hit;
        ray_tag[k] = tag;
    }
}

// A box within range: the rays that can reach its bounding circle.
fn offer_box(origin: vec2<f32>, b: vec4<i32>, tag: u32) {
    let w = f32(b.z - b.x);
    let h = f32(b.w - b.y);
    let centre = vec2<f32>(f32(b.x + b.z) * 0.5, f32(b.y + b.w) * 0.5);
    let range = ray_range(centre.x - origin.x, centre.y - origin.y, 0.5 * sqrt(w * w + h * h) + 1.0);
    var k = range.x;
    for (var e = 0u; e < range.y; e++) {
        offer(k, ray_box(origin, ray_dirs_at(k), b), tag);
        k = select(k + 1u, 0u, k + 1u == params.rays);
    }
}

fn offer_circle(o: Vec2i, c: Vec2i, r: i32, tag: u32) {
    let range = ray_range(f32(c.x - o.x), f32(c.y - o.y), f32(r) + 1.0);
    var k = range.x;
    for (var e = 0u; e < range.y; e++) {
        offer(k, ray_circle(o, ray_dirs_at(k), c, r), tag);
        k = select(k + 1u, 0u, k + 1u == params.rays);
    }
}

fn cast_rays_at(f: u32, i: u32, id: u32) {
    let n = params.lifters;
    let o = pos[id];
    let origin = vec2<f32>(f32(o.x), f32(o.y));
    let l = params.ray_length;
    let lf = f32(l);
    for (var k = 0u; k < params.rays; k++) {
        let wall = ray_walls(origin, ray_dirs_at(k));
        ray_d[k] = lf;
        ray_tag[k] = NO_HIT;
        if (wall <= lf) {
            ray_d[k] = wall;
            ray_tag[k] = TAG_OBSTACLE;
        }
    }
    // The static solids within ray range (cast_rays.rs): boxes, then trucks, in index
    // order, as the fixed order asks.
    let c = grid_cell(ray_grid_at(0), ray_grid_at(1), o.x, o.y);
    for (var e = ray_grid_at(c); e < ray_grid_at(c + 1u); e++) {
        let id = ray_grid_at(e);
        let rect = solid_rect(id);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            offer_box(origin, rect, solid_tag(id));
        }
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        let rect = machine_box(machines_at(m), shuttle[f * ms + m].offset);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            offer_box(origin, rect, TAG_MACHINE);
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
            offer_circle(o, c, lr, TAG_LIFTER);
        }
    }
    let hr = params.human_radius;
    let hs = stride_human();
    for (var h = 0u; h < params.humans; h++) {
        let c = human_pos[f * hs + h];
        let dx = c.x - o.x;
        let dy = c.y - o.y;
        if (dx * dx + dy * dy <= (l + hr) * (l + hr)) {
            offer_circle(o, c, hr, TAG_HUMAN);
        }
    }
    // Bricks by group (`brick_bounds`, the bricks' centres grown by half a brick, holds
    // every floor brick of the group): first which groups can be in range, then in those
    // the rays for each brick on the floor and in range, lowest index first. A lane runs
    // the brick loads of the most groups any lane of its subgroup has in range (a few of
    // a factory's), not of every brick: on lavapipe the loads are what costs (docs/gpu.md).
    let hb = params.brick_half;
    let first_brick = f * params.bricks;
    let first_group = f * stride_brick_group();
    let groups = (params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP;
    for (var base = 0u; base < groups; base += 32u) {
        var near = 0u;
        for (var k = 0u; k < 32u && base + k < groups; k++) {
            if (group_within(first_group + base + k, o, hb, l)) {
                near |= 1u << k;
            }
        }
        while (near != 0u) {
            let first = (base + countTrailingZeros(near)) * BRICK_GROUP;
            near &= near - 1u;
            // Each brick loaded once and offered at once: a mask of those in range first,
            // and a second load of each for its rays, took 9 % longer (docs/gpu.md).
            for (var k = 0u; k < BRICK_GROUP; k++) {
                let b = first + k;
                let x = bricks[first_brick + min(b, params.bricks - 1u)];
                if (b < params.bricks && x.holder == BRICK_ON_FLOOR
                    && dist2_point_box(o.x, o.y, x.x - hb, x.y - hb, x.x + hb, x.y + hb) <= l * l) {
                    offer_box(origin, vec4<i32>(x.x - hb, x.y - hb, x.x + hb, x.y + hb), TAG_BRICK);
                }
            }
        }
    }
    for (var k = 0u; k < params.rays; k++) {
        observe_ray(id, k, ray_d[k], ray_tag[k]);
    }
}
