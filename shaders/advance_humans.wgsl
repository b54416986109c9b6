// Humans walk their loops, pause at random on reaching a waypoint, and wait when they
// would newly touch a lifter (old positions) or a machine (new positions); after
// `yield_patience` steps of waiting one turns back. One thread per (factory, human).
//
// The lifters and machines are loaded once per subgroup (shaders/lib/shared_loads/), so
// every thread tests its step against them, pausing or not, before it looks at its pause,
// and only the threads inside the chunk write.

fn advance_humans_at(f: u32, h: u32, id: u32) {
    let route = routes_at(h);
    let w = walk[id];
    let here = human_pos[id];
    let goal = waypoints_at(route.first + w.target_);
    let dx = goal.x - here.x;
    let dy = goal.y - here.y;
    let dist = isqrt(dx * dx + dy * dy);
    let speed = params.human_speed;
    let arrived = dist <= speed;
    var next = goal;
    if (!arrived) {
        next = Vec2i(here.x + dx * speed / dist, here.y + dy * speed / dist);
    }
    // Both called before the `||`, which would leave lanes out of the second.
    let hits_lifter = lifter_newly_hit_shared(f, here, next, params.human_radius + params.lifter_radius);
    let hits_machine = machine_newly_hit_shared(f, here, next, params.human_radius);
    if (!in_chunk) {
        return;
    }
    if (w.pause > 0u) {
        walk[id].pause = w.pause - 1u;
        return;
    }
    if (hits_lifter || hits_machine) {
        if (w.waited + 1u >= params.yield_patience) {
            // Back the way it came: to the previous waypoint, or the one before when it
            // stands on that one already.
            var back = (w.target_ + route.count - 1u) % route.count;
            let at = waypoints_at(route.first + back);
            if (at.x == here.x && at.y == here.y) {
                back = (w.target_ + route.count - 2u) % route.count;
            }
            walk[id] = Walk(back, 0u, 0u);
        } else {
            walk[id].waited = w.waited + 1u;
        }
        return;
    }
    human_pos[id] = next;
    walk[id].waited = 0u;
    if (arrived) {
        var nw = Walk((w.target_ + 1u) % route.count, 0u, 0u);
        let c = clock[f];
        let gf = chunk.first_factory + f;
        if (draw(params.seed, gf, c.episode, c.step, STREAM_HUMAN_PAUSE, 2u * h) < params.human_pause_threshold) {
            let span = params.human_pause_max - params.human_pause_min + 1u;
            nw.pause = params.human_pause_min + draw(params.seed, gf, c.episode, c.step, STREAM_HUMAN_PAUSE, 2u * h + 1u) % span;
        }
        walk[id] = nw;
    }
}
