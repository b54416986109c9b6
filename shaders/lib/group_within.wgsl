// BrickBounds::within for kernels that bind `brick_bounds`: whether some point of group
// `g`'s bounds, grown by `grow` on every side, lies within `range` of `p`. The x gap
// decides alone most of the time, so the y bounds are loaded only where it does not:
// on lavapipe each word loaded is what costs (docs/gpu.md). An empty group's sentinels
// (x0 > x1) stay apart when grown, so it is never within; a real group lies on the
// floor, so its squared gaps fit in i32.
fn group_within(g: u32, p: Vec2i, grow: i32, range: i32) -> bool {
    let xs = brick_bounds[g].x;
    let x0 = bounds_lo(xs) - grow;
    let x1 = bounds_hi(xs) + grow;
    let gx = max(max(x0 - p.x, 0), p.x - x1);
    var within = false;
    if (x0 <= x1 && gx <= range) {
        let ys = brick_bounds[g].y;
        let y0 = bounds_lo(ys) - grow;
        let y1 = bounds_hi(ys) + grow;
        let gy = max(max(y0 - p.y, 0), p.y - y1);
        within = gx * gx + gy * gy <= range * range;
    }
    return within;
}
