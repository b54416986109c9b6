// nearest_active_shared of shaders/lib/shared_loads/nearest_active.wgsl, for a device without
// subgroups or where GpuOptions::plain_loads asks: every lane loads every object itself.

fn nearest_active_shared(f: u32, at: array<Vec2i, BRICK_GROUP>) -> array<i32, BRICK_GROUP> {
    var points = at;
    var best: array<i32, BRICK_GROUP>;
    for (var k = 0u; k < BRICK_GROUP; k++) {
        best[k] = nearest_active(f, points[k]);
    }
    return best;
}
