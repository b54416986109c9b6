// Moving machines advance along their lanes, or wait when they would newly touch a
// lifter or a human (old positions); after `yield_patience` steps of waiting one
// reverses. One thread per (factory, machine).

fn newly_overlaps(now: vec4<i32>, later: vec4<i32>, c: Vec2i, r: i32) -> bool {
    return circle_overlaps_rect(c.x, c.y, r, later) && !circle_overlaps_rect(c.x, c.y, r, now);
}

fn advance_machines_at(f: u32, m: u32, id: u32) {
    let path = machines_at(m);
    let sh = shuttle[id];
    var next = sh.offset + sh.dir * path.speed;
    var dir = sh.dir;
    if (next >= path.length) {
        next = path.length;
        dir = -1;
    }
    if (next <= 0) {
        next = 0;
        dir = 1;
    }
    let now = machine_box(path, sh.offset);
    let later = machine_box(path, next);
    var blocked = false;
    for (var i = 0u; i < params.lifters; i++) {
        blocked = blocked || newly_overlaps(now, later, pos[f * params.lifters + i], params.lifter_radius);
    }
    let hs = stride_human();
    for (var h = 0u; h < params.humans; h++) {
        blocked = blocked || newly_overlaps(now, later, human_pos[f * hs + h], params.human_radius);
    }
    if (!blocked) {
        shuttle[id] = Shuttle(next, dir, 0u);
    } else if (sh.waited + 1u >= params.yield_patience) {
        shuttle[id] = Shuttle(sh.offset, -sh.dir, 0u);
    } else {
        shuttle[id].waited = sh.waited + 1u;
    }
}
