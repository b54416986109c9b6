// nearest_active (shaders/lib/nearest_active.wgsl) for the BRICK_GROUP points of a group
// of bricks (assign_owners), from shared loads: each lifter is loaded and passed on once
// for all of them. Ties to the lower index, as the lifters come in index order.
fn nearest_active_shared(f: u32, at: array<Vec2i, BRICK_GROUP>) -> array<i32, BRICK_GROUP> {
    let s = share(f, params.lifters);
    var points = at;
    var best: array<i32, BRICK_GROUP>;
    var best_d: array<i32, BRICK_GROUP>;
    for (var k = 0u; k < BRICK_GROUP; k++) {
        best[k] = NONE;
        best_d[k] = 2147483647;
    }
    for (var t = 0u; t < s.rounds; t++) {
        let i = share_index(s, t);
        let p = pos[i];
        let on = health[i].active_;
        for (var j = 0u; j < params.lifters; j++) {
            let holder = share_holder(s, t, j);
            let lane = u32(max(holder, 0));
            // Every shuffle before the test: `&&` would leave lanes out of one after it.
            let q = Vec2i(subgroupShuffle(p.x, lane), subgroupShuffle(p.y, lane));
            let q_on = subgroupShuffle(on, lane);
            for (var k = 0u; k < BRICK_GROUP; k++) {
                let d = dist2(q, points[k]);
                if (holder >= 0 && q_on != 0u && d < best_d[k]) {
                    best[k] = i32(j);
                    best_d[k] = d;
                }
            }
        }
    }
    return best;
}
