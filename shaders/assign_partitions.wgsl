// Every lifter's neighbour slots and partition cell (src/sim/rules/assign_partitions.rs).
// One thread per (factory, lifter). Neighbourhood is decided exactly in integers; the cell polygon is
// clipped in f32 with the CPU's operation order.

// The factory's lifters, read once per thread: every test below visits them many times.
var<private> lpos: array<Vec2i, SCENE_LIFTERS>;
var<private> lup: array<bool, SCENE_LIFTERS>;

// partition::shares_edge: whether the cells of active lifters i and j of local factory f
// share an edge of positive length. Each constraint is `a · t ≤ b` on the bisector
// parameter t; the bounds are fractions num / den with den > 0.
fn shares_edge(f: u32, i: u32, j: u32) -> bool {
    let n = params.lifters;
    let pi = lpos[i];
    let pj = lpos[j];
    let qj = Vec2i(pj.x - pi.x, pj.y - pi.y);
    var has_lo = false;
    var has_hi = false;
    var lo = vec2<i32>(0, 1);
    var hi = vec2<i32>(0, 1);
    var feasible = true;
    for (var c = 0u; c < 4u + n; c++) {
        var a = 0;
        var b = 0;
        if (c == 0u) {
            a = 2 * qj.y;
            b = 2 * pi.x + qj.x;
        } else if (c == 1u) {
            a = -2 * qj.y;
            b = 2 * (params.floor_w - pi.x) - qj.x;
        } else if (c == 2u) {
            a = -2 * qj.x;
            b = 2 * pi.y + qj.y;
        } else if (c == 3u) {
            a = 2 * qj.x;
            b = 2 * (params.floor_h - pi.y) - qj.y;
        } else {
            let k = c - 4u;
            if (k == i || k == j || !lup[k]) {
                continue;
            }
            let pk = lpos[k];
            let qk = Vec2i(pk.x - pi.x, pk.y - pi.y);
            a = 2 * (qk.y * qj.x - qk.x * qj.y);
            b = (qk.x * qk.x + qk.y * qk.y) - (qk.x * qj.x + qk.y * qj.y);
        }
        if (a == 0) {
            if (b < 0) {
                feasible = false;
                break;
            }
        } else {
            var tightened = false;
            if (a > 0) {
                if (!has_hi || fraction_less(b, a, hi.x, hi.y)) {
                    hi = vec2<i32>(b, a);
                    has_hi = true;
                    tightened = true;
                }
            } else if (!has_lo || fraction_less(lo.x, lo.y, -b, -a)) {
                lo = vec2<i32>(-b, -a);
                has_lo = true;
                tightened = true;
            }
            // Bounds only ever tighten, so an empty interval stays empty: the answer
            // is already known.
            if (tightened && has_lo && has_hi && !fraction_less(lo.x, lo.y, hi.x, hi.y)) {
                return false;
            }
        }
    }
    if (!feasible) {
        return false;
    }
    if (has_lo && has_hi) {
        return fraction_less(lo.x, lo.y, hi.x, hi.y);
    }
    return true;
}

// partition::neighbour_slots, written straight to `neighbours`: candidates are taken
// nearest first ((distance, index) order), and the first K that share an edge fill the
// slots, so far lifters are never tested once K neighbours are found. Each next
// candidate is found by a scan for the least key above the last one taken, in
// registers: a sorted array of candidates would live in per-lane scratch memory, with a
// gather or scatter for each access on lavapipe.
fn neighbour_slots(f: u32, i: u32) {
    let n = params.lifters;
    let k = params.neighbour_slots;
    let base = f * stride_neighbour_slot() + i * k;
    var filled = 0u;
    if (lup[i] && k > 0u) {
        let me = lpos[i];
        // Keys are (squared distance, index); both stay below i32::MAX on a 200 m floor.
        let none_left = vec2<i32>(2147483647, 2147483647);
        var last = vec2<i32>(-1, -1);
        loop {
            var next = none_left;
            for (var j = 0u; j < n; j++) {
                let key = vec2<i32>(dist2(me, lpos[j]), i32(j));
                if (j != i && lup[j] && key_less(last, key) && key_less(key, next)) {
                    next = key;
                }
            }
            if (next.y == none_left.y) {
                break;
            }
            last = next;
            let j = u32(next.y);
            if (params.partitions == 0u || shares_edge(f, i, j)) {
                neighbours[base + filled] = i32(j);
                filled += 1u;
                if (filled == k) {
                    break;
                }
            }
        }
    }
    for (var s = filled; s < k; s++) {
        neighbours[base + s] = NONE;
    }
}

fn key_less(a: vec2<i32>, b: vec2<i32>) -> bool {
    return a.x < b.x || (a.x == b.x && a.y < b.y);
}

// (e + 1) % count for a vertex e < count, without the division, which lavapipe runs
// lane by lane.
fn next_vertex(e: u32, count: u32) -> u32 {
    return select(e + 1u, 0u, e + 1u == count);
}

// partition::clip_cell + cell_stats: the floor clipped by every other active lifter's
// bisector, in coordinates relative to lifter i; centroid (floor cm) and area (cm²).
fn cell_stats(f: u32, i: u32) -> CellStats {
    let n = params.lifters;
    if (!lup[i]) {
        return CellStats(0.0, 0.0, 0.0);
    }
    let o = lpos[i];
    let x0 = f32(-o.x);
    let y0 = f32(-o.y);
    let x1 = f32(params.floor_w - o.x);
    let y1 = f32(params.floor_h - o.y);
    // Two polygons, clipped from one into the other in turn.
    var poly: array<array<vec2<f32>, SCENE_CELL_VERTICES>, 2>;
    var cur = 0u;
    poly[0][0] = vec2<f32>(x0, y0);
    poly[0][1] = vec2<f32>(x1, y0);
    poly[0][2] = vec2<f32>(x1, y1);
    poly[0][3] = vec2<f32>(x0, y1);
    var count = 4u;
    // The largest squared distance of a vertex from the lifter, as the CPU folds it.
    var reach2 = 0.0;
    for (var e = 0u; e < 4u; e++) {
        let v = poly[0][e];
        reach2 = max(reach2, v.x * v.x + v.y * v.y);
    }
    for (var j = 0u; j < n; j++) {
        if (j == i || !lup[j] || count == 0u) {
            continue;
        }
        let pj = lpos[j];
        let qx = f32(pj.x - o.x);
        let qy = f32(pj.y - o.y);
        let c = 0.5 * (qx * qx + qy * qy);
        // A bisector farther away than every vertex cannot cut the polygon (the CPU skips
        // it by the same test).
        if (0.25 * (qx * qx + qy * qy) > reach2 * 1.001 + 1.0) {
            continue;
        }
        let nxt = 1u - cur;
        var m = 0u;
        reach2 = 0.0;
        for (var e = 0u; e < count; e++) {
            let u = poly[cur][e];
            let v = poly[cur][next_vertex(e, count)];
            let su = qx * u.x + qy * u.y - c;
            let sv = qx * v.x + qy * v.y - c;
            if (su <= 0.0) {
                poly[nxt][m] = u;
                reach2 = max(reach2, u.x * u.x + u.y * u.y);
                m += 1u;
            }
            if ((su <= 0.0) != (sv <= 0.0)) {
                let t = su / (su - sv);
                let w = vec2<f32>(u.x + t * (v.x - u.x), u.y + t * (v.y - u.y));
                poly[nxt][m] = w;
                reach2 = max(reach2, w.x * w.x + w.y * w.y);
                m += 1u;
            }
        }
        cur = nxt;
        count = m;
    }
    var twice_area = 0.0;
    var cx = 0.0;
    var cy = 0.0;
    for (var e = 0u; e < count; e++) {
        let p = poly[cur][e];
        let q = poly[cur][next_vertex(e, count)];
        let wedge = p.x * q.y - q.x * p.y;
        twice_area += wedge;
        cx += (p.x + q.x) * wedge;
        cy += (p.y + q.y) * wedge;
    }
    if (twice_area <= 0.0) {
        return CellStats(0.0, 0.0, 0.0);
    }
    return CellStats(f32(o.x) + cx / (3.0 * twice_area), f32(o.y) + cy / (3.0 * twice_area), 0.5 * twice_area);
}

fn assign_partitions_at(f: u32, i: u32, id: u32) {
    let n = params.lifters;
    for (var j = 0u; j < n; j++) {
        lpos[j] = pos[f * n + j];
        lup[j] = health[f * n + j].active_ != 0u;
    }
    neighbour_slots(f, i);
    cells[id] = cell_stats(f, i);
}
