// machine_newly_hit_shared of shaders/lib/shared_loads/machine_newly_hit.wgsl, for a device without
// subgroups or where GpuOptions::plain_loads asks: every lane loads every object itself.

fn machine_newly_hit_shared(f: u32, here: Vec2i, next: Vec2i, r: i32) -> bool {
    let ms = stride_machine();
    var hits = false;
    for (var m = 0u; m < params.machines; m++) {
        let b = machine_box(machines_at(m), shuttle[f * ms + m].offset);
        hits = hits || (circle_overlaps_rect(next.x, next.y, r, b) && !circle_overlaps_rect(here.x, here.y, r, b));
    }
    return hits;
}
