// Every floor brick's owner: the nearest active lifter (NONE for bricks that are
// carried or delivered). One thread per (factory, brick).

fn assign_owners_at(f: u32, b: u32, id: u32) {
    let brick = bricks[id];
    var o = NONE;
    if (brick.holder == BRICK_ON_FLOOR) {
        o = nearest_active(f, Vec2i(brick.x, brick.y));
    }
    owner[id] = o;
}
