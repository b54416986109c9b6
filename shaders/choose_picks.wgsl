// Every empty active lifter chooses the lowest-index floor brick within reach that
// lies in its own partition (any brick within reach when partitions are off). One thread
// per (factory, lifter), skipping a group of bricks whose bounds (`brick_bounds`) are out
// of its reach.
//
// Not one thread per factory, brick by brick for all its lifters: llvmpipe caps the loop
// iterations of one invocation at 65 535, all loops together, and a factory of 64 lifters
// and 768 bricks needs more; the lanes of one factory here read the same bricks, which a
// GPU serves from one cache line.

fn choose_picks_at(f: u32, i: u32, id: u32) {
    var c = NONE;
    if (health[id].active_ != 0u && cargo[id] == NONE) {
        let reach = params.lifter_radius + params.pick_reach;
        let me = pos[id];
        let first_group = f * stride_brick_group();
        let groups = (params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP;
        // Groups in an outer loop of its own, so that lanes skipping different groups
        // still walk the same group index together.
        for (var g = 0u; g < groups && c == NONE; g++) {
            if (!bounds_within(brick_bounds[first_group + g], me, reach)) {
                continue;
            }
            let end = min((g + 1u) * BRICK_GROUP, params.bricks);
            for (var b = g * BRICK_GROUP; b < end; b++) {
                let brick = bricks[f * params.bricks + b];
                let at = Vec2i(brick.x, brick.y);
                if (brick.holder == BRICK_ON_FLOOR && dist2(me, at) <= reach * reach
                    && (params.partitions == 0u || nearest_active(f, at) == i32(i))) {
                    c = i32(b);
                    break;
                }
            }
        }
    }
    candidate[id] = c;
}
