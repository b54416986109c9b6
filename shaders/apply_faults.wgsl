// Scheduled and random failures, and repairs. A failing lifter's brick falls to the
// floor where it stands. One thread per (factory, lifter).

fn apply_faults_at(f: u32, i: u32, id: u32) {
    let c = clock[f];
    let step = c.step;
    let h = health[id];
    if (h.active_ == 0u) {
        if (h.repair_at != 0u && step >= h.repair_at) {
            health[id] = Health(1u, 0u);
        }
        return;
    }
    var repair_after = 0u;
    var fails = false;
    // Every matching entry is visited, so the last one wins, as on the CPU.
    for (var k = 0u; k < params.scheduled_faults; k++) {
        let sf = faults[k];
        if (sf.lifter == i && sf.step == step) {
            fails = true;
            repair_after = sf.repair_after;
        }
    }
    if (!fails && params.fault_threshold != 0u
        && draw(params.seed, chunk.first_factory + f, c.episode, step, STREAM_FAULT, i) < params.fault_threshold) {
        fails = true;
        repair_after = params.repair_steps;
    }
    if (fails) {
        health[id] = Health(0u, select(step + repair_after, 0u, repair_after == 0u));
        vel[id] = Vec2i(0, 0);
        let b = cargo[id];
        if (b != NONE) {
            let p = pos[id];
            bricks[f * params.bricks + u32(b)] = Brick(p.x, p.y, BRICK_ON_FLOOR);
            cargo[id] = NONE;
        }
    }
}
