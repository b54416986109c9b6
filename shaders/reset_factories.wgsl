// The in-place reset that `advance_clock` requests (the CPU twin is
// src/sim/rules/reset_factories.rs): one thread per factory, looping over its entities
// only when the factory asked for a reset or a new collection. A factory resets once an
// episode, so nearly every thread returns at once; a thread per entity slot cost more in
// launching idle threads every step than the loops cost in the rare factory that resets.
// Draws are keyed on the clock that advance_clock left: the new episode at step 0 after a
// reset, the step that completed the collection otherwise.

fn reset_factories_at(f: u32) {
    let rq = requests[f];
    if (rq.reset == 0u && rq.spawns == 0u) {
        return;
    }
    let c = clock[f];
    let gf = chunk.first_factory + f;
    if (rq.reset != 0u) {
        let jit = params.spawn_jitter;
        let span = 2u * u32(jit) + 1u;
        for (var j = 0u; j < params.lifters; j++) {
            let k = f * params.lifters + j;
            let jx = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_LIFTER, 2u * j) % span;
            let jy = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_LIFTER, 2u * j + 1u) % span;
            let s = spawns_at(j);
            pos[k] = Vec2i(s.x + i32(jx) - jit, s.y + i32(jy) - jit);
            vel[k] = Vec2i(0, 0);
            cargo[k] = NONE;
            contact[k] = 0u;
            health[k] = Health(1u, 0u);
        }
        for (var h = 0u; h < params.humans; h++) {
            let route = routes_at(h);
            let start = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_HUMAN, h) % route.count;
            let k = f * stride_human() + h;
            human_pos[k] = waypoints_at(route.first + start);
            walk[k] = Walk((start + 1u) % route.count, 0u, 0u);
        }
        for (var m = 0u; m < params.machines; m++) {
            let path = machines_at(m);
            let r = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_MACHINE, m);
            shuttle[f * stride_machine() + m] = Shuttle(i32(r >> 1u) % (path.length + 1), select(-1, 1, (r & 1u) == 0u), 0u);
        }
    }
    if (rq.spawns != 0u) {
        let slots = params.stock_slots;
        let offset = draw(params.seed, gf, c.episode, rq.step, STREAM_RESET_BRICKS, 0u) % slots;
        let groups = f * stride_brick_group();
        for (var b = 0u; b < params.bricks; b++) {
            let at = stock_at((b + offset) % slots);
            bricks[f * params.bricks + b] = Brick(at.x, at.y, BRICK_ON_FLOOR);
            let g = groups + b / BRICK_GROUP;
            if (b % BRICK_GROUP == 0u) {
                brick_bounds[g] = BrickBounds(bounds_span(at.x, at.x), bounds_span(at.y, at.y));
            } else {
                brick_bounds[g] = extend_bounds(brick_bounds[g], at);
            }
        }
        stats[f].spawned += rq.spawns * params.bricks;
    }
}
