// The factory's clock: deliveries complete collections (bonus to every lifter), every
// lifter's step reward joins what it earned since the last decision, and the episode
// ends after max_steps. One thread per factory. Laying out the new bricks and
// restarting the episode is `reset_factories`' work, one thread per entity; this kernel
// leaves it a ResetRequest.

fn advance_clock_at(f: u32) {
    let n = params.lifters;
    var c = clock[f];
    var st = stats[f];
    var delivered = 0u;
    for (var i = 0u; i < n; i++) {
        delivered += events[f * n + i].dropped;
    }
    c.collection_delivered += delivered;
    st.delivered += delivered;
    st.spawned += params.restock_on_delivery * delivered;
    var rq = ResetRequest(0u, 0u, c.step);
    let collected = c.collection_delivered >= params.bricks;
    if (collected) {
        for (var i = 0u; i < n; i++) {
            events[f * n + i].bonus = 1u;
            reward[f * n + i] += params.reward_collection;
        }
        st.collections += 1u;
        c.collection_delivered = 0u;
        rq.spawns = 1u - params.restock_on_delivery;
    }
    // Decisions start on steps that are multiples of the period (episodes, and staggered
    // starts, begin on one).
    let first_of_decision = c.step % params.decision_period == 0u;
    for (var i = 0u; i < n; i++) {
        let k = f * n + i;
        decision_reward[k] = select(decision_reward[k] + reward[k], reward[k], first_of_decision);
    }
    c.step += 1u;
    c.done = select(0u, 1u, c.step >= params.max_steps);
    if (c.done != 0u) {
        // Bricks still in play are retired; a collection spawned this very step counts
        // whole, as on the CPU, where it lies on the floor before the reset.
        var in_play = params.bricks;
        if (!collected) {
            in_play = 0u;
            for (var b = 0u; b < params.bricks; b++) {
                in_play += select(0u, 1u, bricks[f * params.bricks + b].holder != BRICK_DELIVERED);
            }
        }
        st.retired += in_play;
        st.episodes += 1u;
        c = Clock(0u, c.episode + 1u, 0u, c.done);
        rq = ResetRequest(1u, rq.spawns + 1u, 0u);
    }
    clock[f] = c;
    stats[f] = st;
    requests[f] = rq;
}
