// Scheduled and random failures, and repairs. A failing lifter's brick falls to the
// floor where it stands, and its group's bounds grow to hold it. One thread per factory,
// so that two bricks dropped into one group in the same step both reach its bounds: the
// schedule is read once (the last entry for a lifter wins, as on the CPU), then the
// lifters in turn, so one invocation loops faults + lifters times, far below llvmpipe's
// cap of 65 535 loop iterations per invocation.

var<private> scheduled_now: array<bool, SCENE_LIFTERS>;
var<private> scheduled_repair: array<u32, SCENE_LIFTERS>;

fn apply_faults_at(f: u32) {
    let c = clock[f];
    for (var i = 0u; i < params.lifters; i++) {
        scheduled_now[i] = false;
    }
    for (var k = 0u; k < params.scheduled_faults; k++) {
        let sf = faults_at(k);
        if (sf.step == c.step && sf.lifter < params.lifters) {
            scheduled_now[sf.lifter] = true;
            scheduled_repair[sf.lifter] = sf.repair_after;
        }
    }
    for (var i = 0u; i < params.lifters; i++) {
        fail_or_repair(f, i, f * params.lifters + i, c);
    }
}

fn fail_or_repair(f: u32, i: u32, id: u32, c: Clock) {
    let step = c.step;
    let h = health[id];
    if (h.active_ == 0u) {
        if (h.repair_at != 0u && step >= h.repair_at) {
            health[id] = Health(1u, 0u);
        }
        return;
    }
    var repair_after = scheduled_repair[i];
    var fails = scheduled_now[i];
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
            let g = f * stride_brick_group() + u32(b) / BRICK_GROUP;
            brick_bounds[g] = extend_bounds(brick_bounds[g], p);
            cargo[id] = NONE;
        }
    }
}
