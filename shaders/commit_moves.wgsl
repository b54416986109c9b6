// Accepted proposals become positions; every lifter's step events, collision counters
// and reward start here. One thread per (factory, lifter).

// commit_moves::collision_reward, summed in the same order so the f32 bits agree.
fn collision_reward(hit: u32) -> f32 {
    var r = 0.0;
    if ((hit & HIT_WALL) != 0u) {
        r += params.reward_wall;
    }
    if ((hit & HIT_OBSTACLE) != 0u) {
        r += params.reward_obstacle;
    }
    if ((hit & HIT_MACHINE) != 0u) {
        r += params.reward_obstacle;
    }
    if ((hit & HIT_TRUCK) != 0u) {
        r += params.reward_truck;
    }
    if ((hit & HIT_HUMAN) != 0u) {
        r += params.reward_human;
    }
    if ((hit & HIT_LIFTER) != 0u) {
        r += params.reward_lifter;
    }
    return r;
}

fn flag(hit: u32, bit: u32) -> u32 {
    return select(0u, 1u, (hit & bit) != 0u);
}

fn commit_moves_at(f: u32, i: u32, id: u32) {
    let hit = blocked[id];
    let q = proposal[id];
    if (hit == 0u) {
        let p = pos[id];
        vel[id] = Vec2i(q.x - p.x, q.y - p.y);
        pos[id] = q;
    } else {
        vel[id] = Vec2i(0, 0);
    }
    let began = hit & ~contact[id];
    contact[id] = hit;
    events[id] = StepEvents(hit, 0u, 0u, 0u, began);
    reward[id] = collision_reward(select(hit, began, params.per_contact != 0u));
    // Only a lane that hit something loads and stores its totals: lavapipe skips the
    // loads and stores of lanes an `if` leaves out (docs/gpu.md). A contact begins only
    // on a hit, so its counters are inside the same test.
    if (hit != 0u) {
        var t = totals[id];
        t.wall += flag(hit, HIT_WALL);
        t.obstacle += flag(hit, HIT_OBSTACLE);
        t.machine += flag(hit, HIT_MACHINE);
        t.truck += flag(hit, HIT_TRUCK);
        t.human += flag(hit, HIT_HUMAN);
        t.lifter += flag(hit, HIT_LIFTER);
        t.contact_wall += flag(began, HIT_WALL);
        t.contact_obstacle += flag(began, HIT_OBSTACLE);
        t.contact_machine += flag(began, HIT_MACHINE);
        t.contact_truck += flag(began, HIT_TRUCK);
        t.contact_human += flag(began, HIT_HUMAN);
        t.contact_lifter += flag(began, HIT_LIFTER);
        totals[id] = t;
    }
}
