// Every floor brick's owner: the nearest active lifter (NONE for bricks that are
// carried or delivered), a byte a brick in its group's word (OWNER_BITS). One thread per
// (factory, group of bricks), so that a word has one writer and the lifters are read once
// for the group's bricks.
//
// The lifters are loaded once per subgroup (nearest_active_shared), so every thread
// takes part in that, whatever its bricks (a last group may be short), and only the
// threads inside the chunk write.

fn assign_owners_at(f: u32, g: u32, id: u32) {
    var at: array<Vec2i, BRICK_GROUP>;
    var on_floor: array<bool, BRICK_GROUP>;
    for (var k = 0u; k < BRICK_GROUP; k++) {
        let b = g * BRICK_GROUP + k;
        let brick = bricks[f * params.bricks + min(b, params.bricks - 1u)];
        at[k] = Vec2i(brick.x, brick.y);
        on_floor[k] = b < params.bricks && brick.holder == BRICK_ON_FLOOR;
    }
    var nearest = nearest_active_shared(f, at);
    var word = 0u;
    for (var k = 0u; k < BRICK_GROUP; k++) {
        // NONE's low byte is OWNER_MASK, "no owner" (lifters are fewer).
        word |= select(OWNER_MASK, u32(nearest[k]) & OWNER_MASK, on_floor[k]) << (k * OWNER_BITS);
    }
    if (in_chunk) {
        owner[id] = word;
    }
}
