// Humans walk their loops, pause at random on reaching a waypoint, and wait when they
// would newly touch a lifter (old positions) or a machine (new positions); after
// `yield_patience` steps of waiting one turns back. One thread per (factory, human).

fn advance_humans_at(f: u32, h: u32, id: u32) {
    let route = routes[h];
    let w = walk[id];
    if (w.pause > 0u) {
        walk[id].pause = w.pause - 1u;
        return;
    }
    let here = human_pos[id];
    let goal = waypoints[route.first + w.target_];
    let dx = goal.x - here.x;
    let dy = goal.y - here.y;
    let dist = isqrt(dx * dx + dy * dy);
    let speed = params.human_speed;
    let arrived = dist <= speed;
    var next = goal;
    if (!arrived) {
        next = Vec2i(here.x + dx * speed / dist, here.y + dy * speed / dist);
    }
    let rl = params.human_radius + params.lifter_radius;
    var hits = false;
    for (var i = 0u; i < params.lifters; i++) {
        let l = pos[f * params.lifters + i];
        hits = hits || (circles_overlap(next, l, rl) && !circles_overlap(here, l, rl));
    }
    let ms = stride_machine();
    for (var m = 0u; m < params.machines; m++) {
        let b = machine_box(machines[m], shuttle[f * ms + m].offset);
        hits = hits || (circle_overlaps_rect(next.x, next.y, params.human_radius, b)
            && !circle_overlaps_rect(here.x, here.y, params.human_radius, b));
    }
    if (hits) {
        if (w.waited + 1u >= params.yield_patience) {
            // Back the way it came: to the previous waypoint, or the one before when it
            // stands on that one already.
            var back = (w.target_ + route.count - 1u) % route.count;
            let at = waypoints[route.first + back];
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
