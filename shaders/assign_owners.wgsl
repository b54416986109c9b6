// 7a. Every floor brick's owner: the nearest active lifter (NONE for bricks that are
// carried or delivered). One thread per (factory, brick).

@compute @workgroup_size(WORKGROUP)
fn assign_owners(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
                 @builtin(local_invocation_index) lid: u32) {
    let id = thread_index(wid, groups, lid);
    if (id >= chunk.factories * params.bricks) {
        return;
    }
    let f = id / params.bricks;
    let brick = bricks[id];
    var o = NONE;
    if (brick.holder == BRICK_ON_FLOOR) {
        o = nearest_active(f, Vec2i(brick.x, brick.y));
    }
    owner[id] = o;
}
