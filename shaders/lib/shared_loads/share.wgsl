// Loads shared by a subgroup's lanes (ArraySizes::subgroup_loads): what every function in
// this folder uses. In a loop over the objects of its factory (its lifters, its
// machines), every lane of a subgroup loads one object of the factories the subgroup
// spans, and the others take it by subgroupShuffle.
// lavapipe turns each storage word a lane loads into a loop over its eight lanes
// (docs/gpu.md, "What a lavapipe step costs"), so this loads a word once per lane rather
// than once per object and lane. The same functions without subgroups are in
// shaders/lib/plain_loads/, a file each.
//
// A shuffle from a lane that is not running is undefined, so every lane of the subgroup
// must call these functions together: the generated entry point keeps the lanes past the
// chunk running (`in_chunk`), and a caller evaluates them outside any `if` or `||` that
// could leave a lane out.

var<private> subgroup_lane: u32;
var<private> subgroup_lanes: u32;

// Who loads and who holds what in a loop over `count` objects of each lane's factory.
// The span is those objects of the factories from the subgroup's first to its last, in
// order; round `t` loads span object `t * lanes + lane` in each lane. A lane's own object
// `j` is span object `own + j`, held in the one round that holds it, so a lane sees its
// objects in index order, once each. A subgroup that is not full (lanes missing from the
// dispatch) cannot share: then each lane loads its own object `t` in round `t` and holds
// it itself (`lanes` 1, `lane` 0, `holder_base` its own lane).
struct Share {
    base: u32,
    span: u32,
    rounds: u32,
    own: i32,
    lanes: u32,
    lane: u32,
    holder_base: u32,
}

fn share(f: u32, count: u32) -> Share {
    let first = subgroupMin(f);
    let span = (subgroupMax(f) - first + 1u) * count;
    let full = subgroupAdd(1u) == subgroup_lanes;
    var s = Share(f * count, count, count, 0, 1u, 0u, subgroup_lane);
    if (full) {
        s = Share(first * count, span, (span + subgroup_lanes - 1u) / subgroup_lanes, i32((f - first) * count),
            subgroup_lanes, subgroup_lane, 0u);
    }
    return s;
}

// The index (factory-major, as the state's arrays) of the object this lane loads in round `t`.
fn share_index(s: Share, t: u32) -> u32 {
    return s.base + min(t * s.lanes + s.lane, s.span - 1u);
}

// The lane that loaded this lane's object `j` in round `t`, or -1 when another round holds it.
fn share_holder(s: Share, t: u32, j: u32) -> i32 {
    let at = s.own + i32(j) - i32(t * s.lanes);
    return select(-1, at + i32(s.holder_base), at >= 0 && at < i32(s.lanes));
}
