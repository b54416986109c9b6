// Every empty active lifter chooses the lowest-index floor brick within reach that
// lies in its own partition (any brick within reach when partitions are off). One thread
// per (factory, lifter), skipping a group of bricks whose bounds (`brick_bounds`) are out
// of its reach.
//
// Not one thread per factory, brick by brick for all its lifters: llvmpipe caps the loop
// iterations of one invocation at 65 535, all loops together, and a factory of 64 lifters
// and 768 bricks needs more; the lanes of one factory here read the same bricks, which a
// GPU serves from one cache line.

// The lowest-index brick of group `g` that lifter `i` may pick, or NONE: its floor bricks
// within reach go into a mask first, and only those get the partition test.
fn pick_in_group(f: u32, i: u32, g: u32, me: Vec2i, reach: i32) -> i32 {
    let first = g * BRICK_GROUP;
    var floor_in_reach = 0u;
    for (var b = first; b < min(first + BRICK_GROUP, params.bricks); b++) {
        let brick = bricks[f * params.bricks + b];
        if (brick.holder == BRICK_ON_FLOOR && dist2(me, Vec2i(brick.x, brick.y)) <= reach * reach) {
            floor_in_reach |= 1u << (b - first);
        }
    }
    while (floor_in_reach != 0u) {
        let b = first + countTrailingZeros(floor_in_reach);
        floor_in_reach &= floor_in_reach - 1u;
        let brick = bricks[f * params.bricks + b];
        if (params.partitions == 0u || nearest_active(f, Vec2i(brick.x, brick.y)) == i32(i)) {
            return i32(b);
        }
    }
    return NONE;
}

fn choose_picks_at(f: u32, i: u32, id: u32) {
    var c = NONE;
    let wants = health[id].active_ != 0u && cargo[id] == NONE;
    let reach = params.lifter_radius + params.pick_reach;
    let me = pos[id];
    let groups = (params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP;
    // Masks first, work after: which groups are within reach (32 at a time, from loads the
    // subgroup's lanes share, so every lane takes part whether it wants a brick or not),
    // then which of a group's bricks lie on the floor within reach, and only for those the
    // partition test. lavapipe runs the body of an `if` for the whole vector of lanes
    // even when none takes it, so a skipped group cost its brick loads and its
    // nearest_active scan all the same; a loop over set bits runs only as often as the
    // most bits any lane has.
    for (var base = 0u; base < groups; base += 32u) {
        let in_reach = near_groups_shared(f, base, min(32u, groups - base), me, 0, reach);
        var near = select(0u, in_reach, wants && c == NONE);
        while (near != 0u && c == NONE) {
            c = pick_in_group(f, i, base + countTrailingZeros(near), me, reach);
            near &= near - 1u;
        }
    }
    if (in_chunk) {
        candidate[id] = c;
    }
}
