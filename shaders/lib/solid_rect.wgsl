// Scenario::solid_rect for kernels that bind `boxes` and `trucks`: the rectangle of solid
// `id` of a broad-phase grid, box `id` below params.boxes, truck `id - boxes` above.
fn solid_rect(id: u32) -> vec4<i32> {
    if (id < params.boxes) {
        let b = boxes_at(id);
        return vec4<i32>(b.x0, b.y0, b.x1, b.y1);
    }
    let t = trucks_at(id - params.boxes);
    return vec4<i32>(t.x0, t.y0, t.x1, t.y1);
}
