// near_groups_shared of shaders/lib/shared_loads/near_groups.wgsl, for a device without
// subgroups or where GpuOptions::plain_loads asks: every lane tests its own groups.

fn near_groups_shared(f: u32, base: u32, count: u32, p: Vec2i, grow: i32, range: i32) -> u32 {
    let first = f * stride_brick_group() + base;
    var near = 0u;
    for (var k = 0u; k < count; k++) {
        if (group_within(first + k, p, grow, range)) {
            near |= 1u << k;
        }
    }
    return near;
}
