// 4a. Every empty active lifter chooses the lowest-index floor brick within reach that
// lies in its own partition (any brick within reach when partitions are off). One thread
// per (factory, lifter).

@compute @workgroup_size(WORKGROUP)
fn choose_picks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let id = thread_index(wid, groups, lid);
    let n = params.lifters;
    if (id >= chunk.factories * n) {
        return;
    }
    let f = id / n;
    let i = id % n;
    var c = NONE;
    if (health[id].active_ != 0u && cargo[id] == NONE) {
        let reach = params.lifter_radius + params.pick_reach;
        let me = pos[id];
        for (var b = 0u; b < params.bricks; b++) {
            let brick = bricks[f * params.bricks + b];
            let at = Vec2i(brick.x, brick.y);
            if (brick.holder == BRICK_ON_FLOOR && dist2(me, at) <= reach * reach
                && (params.partitions == 0u || nearest_active(f, at) == i32(i))) {
                c = i32(b);
                break;
            }
        }
    }
    candidate[id] = c;
}
