// 5. A loaded active lifter whose centre is in a truck's drop zone delivers its brick. One
// thread per (factory, lifter); a carried brick has exactly one holder.

@compute @workgroup_size(WORKGROUP)
fn drop_bricks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let id = thread_index(wid, groups, lid);
    let n = params.lifters;
    if (id >= chunk.factories * n) {
        return;
    }
    let f = id / n;
    let c = cargo[id];
    if (c == NONE || health[id].active_ == 0u) {
        return;
    }
    let l = pos[id];
    var in_zone = false;
    for (var k = 0u; k < params.trucks; k++) {
        let t = trucks[k];
        in_zone = in_zone || (l.x >= t.zone_x0 && l.x <= t.zone_x1 && l.y >= t.zone_y0 && l.y <= t.zone_y1);
    }
    if (in_zone) {
        bricks[f * params.bricks + u32(c)].holder = BRICK_DELIVERED;
        cargo[id] = NONE;
        events[id].dropped = 1u;
        reward[id] += params.reward_drop;
        totals[id].drops += 1u;
    }
}
