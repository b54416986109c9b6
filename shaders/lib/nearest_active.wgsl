// assign_owners::nearest_active for kernels that bind `pos` and `health`: the active lifter of
// local factory `f` nearest to `at` (exact squared distance, ties to the lower index), or
// NONE when no lifter is active.
fn nearest_active(f: u32, at: Vec2i) -> i32 {
    var best = NONE;
    var best_d = 2147483647;
    for (var j = 0u; j < params.lifters; j++) {
        let k = f * params.lifters + j;
        let d = dist2(pos[k], at);
        if (health[k].active_ != 0u && d < best_d) {
            best = i32(j);
            best_d = d;
        }
    }
    return best;
}
