// 4b. A lifter picks its candidate unless a lower-index lifter chose the same brick. One
// thread per (factory, lifter); only the winner writes its brick, so no two threads write
// one entry.

@compute @workgroup_size(WORKGROUP)
fn resolve_picks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
                 @builtin(local_invocation_index) lid: u32) {
    let id = thread_index(wid, groups, lid);
    let n = params.lifters;
    if (id >= chunk.factories * n) {
        return;
    }
    let f = id / n;
    let i = id % n;
    let c = candidate[id];
    if (c == NONE) {
        return;
    }
    for (var j = 0u; j < i; j++) {
        if (candidate[f * n + j] == c) {
            return;
        }
    }
    cargo[id] = c;
    bricks[f * params.bricks + u32(c)].holder = i32(i);
    events[id].picked = 1u;
    reward[id] += params.reward_pick;
    totals[id].picks += 1u;
}
