// Loads shared by a subgroup's lanes (ArraySizes::subgroup_loads): every lane loads one
// object of the factories its subgroup spans, and the others take it with
// subgroupShuffle. lavapipe turns each storage word a lane loads into a loop over its
// eight lanes (docs/gpu.md, "What a lavapipe step costs"), so for a loop over the
// factory's objects this loads a word once per lane rather than once per object and lane.
// The generated entry point keeps every lane of the subgroup running (`in_chunk`), as a
// shuffle from a lane that does not run is undefined. The same function without
// subgroups is in shared_loads_plain.wgsl.

var<private> subgroup_lane: u32;
var<private> subgroup_lanes: u32;

// nearest_active (shaders/lib/nearest_active.wgsl) from shared loads. Round `t` loads
// object `t * subgroup_lanes + subgroup_lane` of the span, the lifters of the factories
// from the subgroup's first to its last, in order; a lane then takes lifter `j` of its
// own factory from the lane that loaded it, in the one round that holds it. So each lane
// sees its factory's lifters in index order, once each, and ties go to the lower index as
// in nearest_active. A subgroup that is not full (lanes missing from the dispatch) loads
// for itself instead: each path is a loop that runs 0 times when not taken, as lavapipe
// runs the body of an `if` whether or not a lane takes it.
fn nearest_active_shared(f: u32, at: Vec2i) -> i32 {
    let n = params.lifters;
    let first = subgroupMin(f);
    let span = (subgroupMax(f) - first + 1u) * n;
    let full = subgroupAdd(1u) == subgroup_lanes;
    let own = i32((f - first) * n);
    var best = NONE;
    var best_d = 2147483647;
    let rounds = select(0u, (span + subgroup_lanes - 1u) / subgroup_lanes, full);
    for (var t = 0u; t < rounds; t++) {
        let k = first * n + min(t * subgroup_lanes + subgroup_lane, span - 1u);
        let p = pos[k];
        let on = health[k].active_;
        let window = i32(t * subgroup_lanes);
        for (var j = 0u; j < n; j++) {
            let loader = own + i32(j) - window;
            let lane = u32(clamp(loader, 0, i32(subgroup_lanes) - 1));
            let q = Vec2i(subgroupShuffle(p.x, lane), subgroupShuffle(p.y, lane));
            let d = dist2(q, at);
            if (loader == i32(lane) && subgroupShuffle(on, lane) != 0u && d < best_d) {
                best = i32(j);
                best_d = d;
            }
        }
    }
    let alone = select(n, 0u, full);
    for (var j = 0u; j < alone; j++) {
        let k = f * n + j;
        let d = dist2(pos[k], at);
        if (health[k].active_ != 0u && d < best_d) {
            best = i32(j);
            best_d = d;
        }
    }
    return best;
}
