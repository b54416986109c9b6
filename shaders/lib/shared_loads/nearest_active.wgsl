// nearest_active (shaders/lib/nearest_active.wgsl) from shared loads: ties to the lower
// index, as the lifters come in index order.
fn nearest_active_shared(f: u32, at: Vec2i) -> i32 {
    let s = share(f, params.lifters);
    var best = NONE;
    var best_d = 2147483647;
    for (var t = 0u; t < s.rounds; t++) {
        let k = share_index(s, t);
        let p = pos[k];
        let on = health[k].active_;
        for (var j = 0u; j < params.lifters; j++) {
            let holder = share_holder(s, t, j);
            let lane = u32(max(holder, 0));
            // Every shuffle before the test: `&&` would leave lanes out of one after it.
            let q = Vec2i(subgroupShuffle(p.x, lane), subgroupShuffle(p.y, lane));
            let q_on = subgroupShuffle(on, lane);
            let d = dist2(q, at);
            if (holder >= 0 && q_on != 0u && d < best_d) {
                best = i32(j);
                best_d = d;
            }
        }
    }
    return best;
}
