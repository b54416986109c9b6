// Whether a circle of radius `r` moving from `here` to `next` newly touches a lifter of
// factory `f` (advance_humans).
fn lifter_newly_hit_shared(f: u32, here: Vec2i, next: Vec2i, r: i32) -> bool {
    let s = share(f, params.lifters);
    var hits = false;
    for (var t = 0u; t < s.rounds; t++) {
        let p = pos[share_index(s, t)];
        for (var j = 0u; j < params.lifters; j++) {
            let holder = share_holder(s, t, j);
            let lane = u32(max(holder, 0));
            let l = Vec2i(subgroupShuffle(p.x, lane), subgroupShuffle(p.y, lane));
            hits = hits || (holder >= 0 && circles_overlap(next, l, r) && !circles_overlap(here, l, r));
        }
    }
    return hits;
}
