// nearest_active_shared of shaders/lib/shared_loads/nearest_active.wgsl, for a device without
// subgroups or where GpuOptions::plain_loads asks: every lane loads every object itself.

fn nearest_active_shared(f: u32, at: Vec2i) -> i32 {
    return nearest_active(f, at);
}
