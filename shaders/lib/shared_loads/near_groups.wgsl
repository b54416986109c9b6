// Which groups `base .. base + count` (count ≤ 32) of local factory `f` have bounds, grown
// by `grow`, within `range` of `p` (BrickBounds::within): bit k for group base + k, from
// shared loads. Each round every lane loads both words of one group of the factories the
// subgroup spans, and every lane tests those of its own factory; group_within, which each
// lane runs for its own groups in shaders/lib/plain_loads/near_groups.wgsl, loads 18
// words a lifter on paper-6 where this loads 10 and shuffles (docs/gpu.md).
fn near_groups_shared(f: u32, base: u32, count: u32, p: Vec2i, grow: i32, range: i32) -> u32 {
    let s = share(f, count);
    let per = max(count, 1u);
    let first = s.base / per;
    // The group this lane loads in round t, span object t · lanes + lane: the factory
    // `factory` on from the first and its group `group` from `base`, moved on by `lanes`
    // groups a round without a division.
    var object = s.lane;
    var factory = object / per;
    var group = object - factory * per;
    let stride = stride_brick_group();
    var near = 0u;
    for (var t = 0u; t < s.rounds; t++) {
        var xs = 0u;
        var ys = 0u;
        if (object < s.span) {
            let g = (first + factory) * stride + base + group;
            xs = brick_bounds[g].x;
            ys = brick_bounds[g].y;
        }
        for (var k = 0u; k < s.lanes; k++) {
            let holder = s.holder_base + k;
            let x = subgroupShuffle(xs, holder);
            let y = subgroupShuffle(ys, holder);
            let j = i32(t * s.lanes + k) - s.own;
            if (j >= 0 && j < i32(count) && bounds_within(x, y, p, grow, range)) {
                near |= 1u << u32(j);
            }
        }
        object += s.lanes;
        group += s.lanes;
        while (group >= per) {
            group -= per;
            factory += 1u;
        }
    }
    return near;
}

// group_within (shaders/lib/group_within.wgsl) on a group's two words, loaded already. An
// empty group's sentinels (x0 > x1) stay apart when grown, so it is never within (its
// gaps may wrap, which WGSL defines); a real group's squared gaps fit in i32.
fn bounds_within(xs: u32, ys: u32, p: Vec2i, grow: i32, range: i32) -> bool {
    let x0 = bounds_lo(xs) - grow;
    let x1 = bounds_hi(xs) + grow;
    let y0 = bounds_lo(ys) - grow;
    let y1 = bounds_hi(ys) + grow;
    let gx = max(max(x0 - p.x, 0), p.x - x1);
    let gy = max(max(y0 - p.y, 0), p.y - y1);
    return x0 <= x1 && gx <= range && gx * gx + gy * gy <= range * range;
}
