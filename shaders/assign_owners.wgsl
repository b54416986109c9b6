// Every floor brick's owner: the nearest active lifter (NONE for bricks that are
// carried or delivered). One thread per (factory, brick).
//
// The lifters are loaded once per subgroup (nearest_active_shared), so every thread
// takes part in that, whether its brick lies on the floor or not, and only the threads
// inside the chunk write.

fn assign_owners_at(f: u32, b: u32, id: u32) {
    let brick = bricks[id];
    let nearest = nearest_active_shared(f, Vec2i(brick.x, brick.y));
    if (in_chunk) {
        owner[id] = select(NONE, nearest, brick.holder == BRICK_ON_FLOOR);
    }
}
