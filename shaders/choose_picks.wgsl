// Every empty active lifter chooses the lowest-index floor brick within reach that
// lies in its own partition (any brick within reach when partitions are off). One thread
// per (factory, lifter).

fn choose_picks_at(f: u32, i: u32, id: u32) {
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
