// Every empty active lifter chooses the lowest-index floor brick within reach that
// lies in its own partition (any brick within reach when partitions are off).
//
// One thread per factory, brick by brick: each brick is read once per factory instead of
// once per lifter, and a factory stops reading bricks once every lifter that wants one has
// chosen (or at once when none wants one), and skips a group of bricks whose bounds
// (`brick_bounds`) no waiting lifter reaches. Bricks come in index order, so a lifter's first
// choice is its lowest-index one, as in the CPU twin's lifter-by-lifter loop; and a brick
// in someone's reach goes only to its owner, the nearest active lifter, so only then is the
// owner looked for.

var<private> lifter_at: array<Vec2i, SCENE_LIFTERS>;
var<private> active_lifter: array<bool, SCENE_LIFTERS>;
var<private> wants_pick: array<bool, SCENE_LIFTERS>;

fn choose_picks_at(f: u32) {
    let n = params.lifters;
    var waiting = 0u;
    for (var i = 0u; i < n; i++) {
        let id = f * n + i;
        candidate[id] = NONE;
        lifter_at[i] = pos[id];
        active_lifter[i] = health[id].active_ != 0u;
        wants_pick[i] = active_lifter[i] && cargo[id] == NONE;
        waiting += select(0u, 1u, wants_pick[i]);
    }
    let reach = params.lifter_radius + params.pick_reach;
    let groups = f * stride_brick_group();
    for (var b = 0u; b < params.bricks && waiting > 0u; b++) {
        if (b % BRICK_GROUP == 0u) {
            // A group whose bounds no waiting lifter reaches holds nothing to pick.
            let bounds = brick_bounds[groups + b / BRICK_GROUP];
            var near = false;
            for (var i = 0u; i < n; i++) {
                near = near || (wants_pick[i] && bounds_within(bounds, lifter_at[i], reach));
            }
            if (!near) {
                b += BRICK_GROUP - 1u;
                continue;
            }
        }
        let brick = bricks[f * params.bricks + b];
        if (brick.holder != BRICK_ON_FLOOR) {
            continue;
        }
        let at = Vec2i(brick.x, brick.y);
        var in_reach = false;
        for (var i = 0u; i < n; i++) {
            in_reach = in_reach || (wants_pick[i] && dist2(lifter_at[i], at) <= reach * reach);
        }
        if (!in_reach) {
            continue;
        }
        if (params.partitions != 0u) {
            // assign_owners::nearest_active, from the lifters already read.
            var owner = n;
            var best = 2147483647;
            for (var i = 0u; i < n; i++) {
                let d = dist2(lifter_at[i], at);
                if (active_lifter[i] && d < best) {
                    owner = i;
                    best = d;
                }
            }
            if (owner < n && wants_pick[owner] && dist2(lifter_at[owner], at) <= reach * reach) {
                candidate[f * n + owner] = i32(b);
                wants_pick[owner] = false;
                waiting -= 1u;
            }
        } else {
            for (var i = 0u; i < n; i++) {
                if (wants_pick[i] && dist2(lifter_at[i], at) <= reach * reach) {
                    candidate[f * n + i] = i32(b);
                    wants_pick[i] = false;
                    waiting -= 1u;
                }
            }
        }
    }
}
