// Ray perception (src/sim/rules/cast_rays.rs) with one thread per (factory, lifter, ray):
// the layout of `GpuOptions::ray_threads`, for GPUs, where shaders/cast_rays.wgsl's thread
// per lifter leaves a warp's lanes waiting on the lifter with the most in range. A
// workgroup holds RAY_BLOCK_LIFTERS lifters of one factory (`block` counts them off), a
// lifter's rays side by side, so the lanes of a lifter run the same loops over the same
// objects: their reads are one broadcast, and they part only for the hit test itself.
// The factory's bricks, the longest of those loops, are staged in workgroup memory a tile
// at a time, read from the storage buffer once per workgroup instead of once per ray.
//
// Objects are visited in the CPU's fixed order behind the same integer range culls, and a
// hit replaces the ray's current one by the same rule, so every ray ends as on the CPU.
// There is no angular cull: the CPU's (`ray_range`) skips only rays that cannot hit
// (`culling_never_changes_a_hit`), and such a ray's test is a MISS, which replaces nothing.

// The brick boxes of the current tile; x0 > x1 marks a brick that is not on the floor.
var<workgroup> tile: array<vec4<i32>, RAY_BLOCK_THREADS>;

const OFF_FLOOR: vec4<i32> = vec4<i32>(1, 0, 0, 0);

// The first hit so far of one ray: its distance and tag.
struct Ray {
    d: f32,
    tag: u32,
}

fn offered(r: Ray, hit: f32, tag: u32) -> Ray {
    if (replaces(hit, r.d, r.tag)) {
        return Ray(hit, tag);
    }
    return r;
}

// The ray `dir` of lifter i of factory f, at `o`, against the walls, the static solids,
// the machines, the other lifters and the humans: everything but the bricks.
fn cast_past_bricks(f: u32, i: u32, o: Vec2i, dir: vec4<f32>) -> Ray {
    let n = params.lifters;
    let origin = vec2<f32>(f32(o.x), f32(o.y));
    let l = params.ray_length;
    var r = Ray(f32(l), NO_HIT);
    let wall = ray_walls(origin, dir);
    if (wall <= r.d) {
        r = Ray(wall, TAG_OBSTACLE);
    }
    let c = grid_cell(ray_grid_at(0), ray_grid_at(1), o.x, o.y);
    for (var e = ray_grid_at(c); e < ray_grid_at(c + 1u); e++) {
        let s = ray_grid_at(e);
        let rect = solid_rect(s);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            r = offered(r, ray_box(origin, dir, rect), solid_tag(s));
        }
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        let rect = machine_box(machines_at(m), shuttle[f * ms + m].offset);
        if (dist2_point_box(o.x, o.y, rect.x, rect.y, rect.z, rect.w) <= l * l) {
            r = offered(r, ray_box(origin, dir, rect), TAG_MACHINE);
        }
    }
    let lr = params.lifter_radius;
    for (var j = 0u; j < n; j++) {
        let p = pos[f * n + j];
        if (j != i && dist2(p, o) <= (l + lr) * (l + lr)) {
            r = offered(r, ray_circle(o, dir, p, lr), TAG_LIFTER);
        }
    }
    let hr = params.human_radius;
    let hs = stride_human();
    for (var h = 0u; h < params.humans; h++) {
        let p = human_pos[f * hs + h];
        if (dist2(p, o) <= (l + hr) * (l + hr)) {
            r = offered(r, ray_circle(o, dir, p, hr), TAG_HUMAN);
        }
    }
    return r;
}

fn cast_rays_at(f: u32, block: u32, lid: u32) {
    let n = params.lifters;
    let rays = max(params.rays, 1u);
    let i = block * RAY_BLOCK_LIFTERS + lid / rays;
    let k = lid % rays;
    // Every thread stages bricks and meets the barriers; only these cast.
    let casts = params.rays > 0u && lid < RAY_BLOCK_LIFTERS * rays && i < n;
    let id = f * n + min(i, n - 1u);
    let o = pos[id];
    let origin = vec2<f32>(f32(o.x), f32(o.y));
    var r = Ray(0.0, NO_HIT);
    var dir = vec4<f32>(0.0);
    if (casts) {
        dir = ray_dirs_at(k);
        r = cast_past_bricks(f, i, o, dir);
    }
    let l = params.ray_length;
    let hb = params.brick_half;
    let first_brick = f * params.bricks;
    for (var base = 0u; base < params.bricks; base += RAY_BLOCK_THREADS) {
        // The tile before this one has been read by every thread.
        workgroupBarrier();
        if (base + lid < params.bricks) {
            let x = bricks[first_brick + base + lid];
            tile[lid] = select(OFF_FLOOR, vec4<i32>(x.x - hb, x.y - hb, x.x + hb, x.y + hb), x.holder == BRICK_ON_FLOOR);
        }
        workgroupBarrier();
        if (casts) {
            let count = min(RAY_BLOCK_THREADS, params.bricks - base);
            for (var e = 0u; e < count; e++) {
                let b = tile[e];
                if (b.x <= b.z && dist2_point_box(o.x, o.y, b.x, b.y, b.z, b.w) <= l * l) {
                    r = offered(r, ray_box(origin, dir, b), TAG_BRICK);
                }
            }
        }
    }
    if (casts) {
        observe_ray(id, k, r.d, r.tag);
    }
}
