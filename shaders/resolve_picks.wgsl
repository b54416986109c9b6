// A lifter picks its candidate unless a lower-index lifter chose the same brick. One
// thread per (factory, lifter); only the winner writes its brick, so no two threads write
// one entry.

fn resolve_picks_at(f: u32, i: u32, id: u32) {
    let n = params.lifters;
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
