// lifter_newly_hit_shared of shaders/lib/shared_loads/lifter_newly_hit.wgsl, for a device without
// subgroups or where GpuOptions::plain_loads asks: every lane loads every object itself.

fn lifter_newly_hit_shared(f: u32, here: Vec2i, next: Vec2i, r: i32) -> bool {
    var hits = false;
    for (var i = 0u; i < params.lifters; i++) {
        let l = pos[f * params.lifters + i];
        hits = hits || (circles_overlap(next, l, r) && !circles_overlap(here, l, r));
    }
    return hits;
}
