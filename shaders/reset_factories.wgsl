// The in-place reset that `advance_clock` requests (the CPU twin is
// src/sim/rules/reset_factories.rs): one thread per (factory, slot), slot j standing for lifter j, human
// j, machine j and brick j of the factory, whichever exist. Draws are keyed on the clock
// that advance_clock left: the new episode at step 0 after a reset, the step that
// completed the collection otherwise.

fn reset_factories_at(f: u32, j: u32, id: u32) {
    let rq = requests[f];
    let c = clock[f];
    let gf = chunk.first_factory + f;
    if (rq.reset != 0u) {
        if (j < params.lifters) {
            let k = f * params.lifters + j;
            let jit = params.spawn_jitter;
            let span = 2u * u32(jit) + 1u;
            let jx = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_LIFTER, 2u * j) % span;
            let jy = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_LIFTER, 2u * j + 1u) % span;
            let s = spawns[j];
            pos[k] = Vec2i(s.x + i32(jx) - jit, s.y + i32(jy) - jit);
            vel[k] = Vec2i(0, 0);
            cargo[k] = NONE;
            health[k] = Health(1u, 0u);
        }
        if (j < params.humans) {
            let route = routes[j];
            let start = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_HUMAN, j) % route.count;
            let k = f * stride_human() + j;
            human_pos[k] = waypoints[route.first + start];
            walk[k] = Walk((start + 1u) % route.count, 0u, 0u);
        }
        if (j < params.machines) {
            let path = machines[j];
            let r = draw(params.seed, gf, c.episode, c.step, STREAM_RESET_MACHINE, j);
            shuttle[f * stride_machine() + j] = Shuttle(i32(r >> 1u) % (path.length + 1), select(-1, 1, (r & 1u) == 0u), 0u);
        }
    }
    if (rq.spawns != 0u) {
        if (j < params.bricks) {
            let slots = params.stock_slots;
            let offset = draw(params.seed, gf, c.episode, rq.step, STREAM_RESET_BRICKS, 0u) % slots;
            let at = stock[(j + offset) % slots];
            bricks[f * params.bricks + j] = Brick(at.x, at.y, BRICK_ON_FLOOR);
        }
        if (j == 0u) {
            stats[f].spawned += rq.spawns * params.bricks;
        }
    }
}
