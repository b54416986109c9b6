// Helpers shared by every kernel: thread indexing, the counter RNG (src/sim/rng.rs),
// exact integer geometry (src/sim/geometry.rs) and a 64-bit product compare for the
// partition test (src/sim/rules/assign_partitions.rs). Nothing here touches a binding,
// so every kernel can include it whatever it binds.

// Dispatches larger than 65 535 workgroups spill into y; this is the thread's linear index.
fn thread_index(wid: vec3<u32>, groups: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * groups.x + wid.x) * WORKGROUP + lid;
}

// ---- Counter RNG, bit for bit src/sim/rng.rs ----

fn mix32(x0: u32) -> u32 {
    var x = x0;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

fn absorb(h: u32, w: u32) -> u32 {
    return mix32(h ^ w) + 0x632be5abu;
}

fn draw(seed: u32, factory: u32, episode: u32, step: u32, stream: u32, item: u32) -> u32 {
    var h = 0x9e3779b9u;
    h = absorb(h, seed);
    h = absorb(h, factory);
    h = absorb(h, episode);
    h = absorb(h, step);
    h = absorb(h, stream);
    h = absorb(h, item);
    return mix32(h);
}

// ---- Integer geometry, src/sim/geometry.rs ----

fn dist2_point_box(px: i32, py: i32, x0: i32, y0: i32, x1: i32, y1: i32) -> i32 {
    let dx = max(max(x0 - px, 0), px - x1);
    let dy = max(max(y0 - py, 0), py - y1);
    return dx * dx + dy * dy;
}

// resolve_moves::outside_walls: whether a disc of radius `r` at `q` crosses a wall of the
// floor_w × floor_h floor.
fn outside_walls(q: Vec2i, r: i32, floor_w: i32, floor_h: i32) -> bool {
    return q.x < r || q.y < r || q.x > floor_w - r || q.y > floor_h - r;
}

fn circle_overlaps_rect(cx: i32, cy: i32, r: i32, b: vec4<i32>) -> bool {
    return dist2_point_box(cx, cy, b.x, b.y, b.z, b.w) < r * r;
}

fn dist2(a: Vec2i, b: Vec2i) -> i32 {
    let dx = a.x - b.x;
    let dy = a.y - b.y;
    return dx * dx + dy * dy;
}

fn circles_overlap(a: Vec2i, b: Vec2i, rsum: i32) -> bool {
    return dist2(a, b) < rsum * rsum;
}

fn same_point(a: Vec2i, b: Vec2i) -> bool {
    return a.x == b.x && a.y == b.y;
}

// u32::isqrt, exact: the f32 estimate is off by at most a few units, and the two loops
// walk it onto the exact value. n < ISQRT_U32_LIMIT, so that (s + 1)² cannot wrap.
fn isqrt_u32(n: u32) -> u32 {
    var s = u32(sqrt(f32(n)));
    while (s * s > n) {
        s -= 1u;
    }
    while ((s + 1u) * (s + 1u) <= n) {
        s += 1u;
    }
    return s;
}

// geometry::isqrt: floor of the square root, 0 for n ≤ 0.
fn isqrt(n: i32) -> i32 {
    return i32(isqrt_u32(u32(max(n, 0))));
}

fn signum(v: i32) -> i32 {
    return select(select(0, -1, v < 0), 1, v > 0);
}

// Entry of a SolidGrid's words (geometry::SolidGrid) that holds the start of the cell
// containing (x, y); the next entry is its end. `nx`, `ny`: the grid's first two words.
// Division truncates toward zero in WGSL as in Rust, so a point off the floor clamps to the
// same cell on both paths.
fn grid_cell(nx: u32, ny: u32, x: i32, y: i32) -> u32 {
    let cx = clamp(x / GRID_CELL, 0, i32(nx) - 1);
    let cy = clamp(y / GRID_CELL, 0, i32(ny) - 1);
    return GRID_HEADER + u32(cy) * nx + u32(cx);
}

// A BrickBounds axis (src/sim/layout.rs): its two ends in one word, the low end in the
// low BOUNDS_END_BITS bits.
fn bounds_span(lo: i32, hi: i32) -> u32 {
    return u32(lo) | (u32(hi) << BOUNDS_END_BITS);
}

fn bounds_lo(span: u32) -> i32 {
    return i32(span & BOUNDS_END_MASK);
}

fn bounds_hi(span: u32) -> i32 {
    return i32(span >> BOUNDS_END_BITS);
}

// BrickBounds::extend.
fn extend_bounds(b: BrickBounds, p: Vec2i) -> BrickBounds {
    return BrickBounds(bounds_span(min(bounds_lo(b.x), p.x), max(bounds_hi(b.x), p.x)),
        bounds_span(min(bounds_lo(b.y), p.y), max(bounds_hi(b.y), p.y)));
}

// A moving machine's box at `offset` cm along its lane (geometry::machine_box).
fn machine_box(p: MachinePath, offset: i32) -> vec4<i32> {
    let x = p.ax + signum(p.bx - p.ax) * offset;
    let y = p.ay + signum(p.by - p.ay) * offset;
    return vec4<i32>(x, y, x + p.w, y + p.h);
}

// ---- 64-bit products from 32-bit halves (WGSL has no portable i64) ----

// a · b as a two's-complement 64-bit number (high word, low word). |a|, |b| < 2^31.
fn mul_wide(a: i32, b: i32) -> vec2<u32> {
    let ua = u32(abs(a));
    let ub = u32(abs(b));
    let a0 = ua & 0xffffu;
    let a1 = ua >> 16u;
    let b0 = ub & 0xffffu;
    let b1 = ub >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    // Below 2^18: no carry is lost.
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    let lo = (p00 & 0xffffu) | (mid << 16u);
    let hi = p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    if ((a < 0) != (b < 0)) {
        let nlo = ~lo + 1u;
        let nhi = ~hi + select(0u, 1u, nlo == 0u);
        return vec2<u32>(nhi, nlo);
    }
    return vec2<u32>(hi, lo);
}

fn less_wide(a: vec2<u32>, b: vec2<u32>) -> bool {
    let ah = bitcast<i32>(a.x);
    let bh = bitcast<i32>(b.x);
    return ah < bh || (ah == bh && a.y < b.y);
}

// a_num / a_den < b_num / b_den for positive denominators (partition.rs `less`).
fn fraction_less(a_num: i32, a_den: i32, b_num: i32, b_den: i32) -> bool {
    return less_wide(mul_wide(a_num, b_den), mul_wide(b_num, a_den));
}
