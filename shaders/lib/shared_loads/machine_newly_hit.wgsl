// Whether a circle of radius `r` moving from `here` to `next` newly touches a moving
// machine of factory `f` (advance_humans). A lane loads a machine's path and shuttle and
// passes on its box.
fn machine_newly_hit_shared(f: u32, here: Vec2i, next: Vec2i, r: i32) -> bool {
    let s = share(f, params.machines);
    var hits = false;
    for (var t = 0u; t < s.rounds; t++) {
        let k = share_index(s, t);
        let mine = machine_box(machines_at(k % params.machines), shuttle[k].offset);
        for (var m = 0u; m < params.machines; m++) {
            let holder = share_holder(s, t, m);
            let lane = u32(max(holder, 0));
            let b = vec4<i32>(subgroupShuffle(mine.x, lane), subgroupShuffle(mine.y, lane),
                subgroupShuffle(mine.z, lane), subgroupShuffle(mine.w, lane));
            hits = hits || (holder >= 0 && circle_overlaps_rect(next.x, next.y, r, b)
                && !circle_overlaps_rect(here.x, here.y, r, b));
        }
    }
    return hits;
}
