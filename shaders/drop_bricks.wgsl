// A loaded active lifter whose centre is in a truck's drop zone delivers its brick. One
// thread per (factory, lifter); a carried brick has exactly one holder.

fn drop_bricks_at(f: u32, i: u32, id: u32) {
    let c = cargo[id];
    if (c == NONE || health[id].active_ == 0u) {
        return;
    }
    let l = pos[id];
    var in_zone = false;
    for (var k = 0u; k < params.trucks; k++) {
        let t = trucks_at(k);
        in_zone = in_zone || (l.x >= t.zone_x0 && l.x <= t.zone_x1 && l.y >= t.zone_y0 && l.y <= t.zone_y1);
    }
    if (in_zone) {
        bricks[f * params.bricks + u32(c)].holder = select(BRICK_DELIVERED, BRICK_ON_FLOOR, params.restock_on_delivery != 0u);
        cargo[id] = NONE;
        events[id].dropped = 1u;
        reward[id] += params.reward_drop;
        totals[id].drops += 1u;
    }
}
