//! Every compile-time constant of the factory, in one place.
//!
//! Scenario-dependent values (floor size, radii, speeds, rewards, ...) are fields of
//! [`crate::scenario::Scenario`]; what lives here is what both paths must agree on at
//! compile time: hard capacity limits, the ray-tag and action encodings, the observation
//! layout and the RNG stream identifiers. The WGSL prelude is generated from this file
//! (see [`crate::layout::wgsl_prelude`]), so a shader can never drift from it.

/// Largest number of lifters in one factory (DESIGN §2.2: must scale to at least 64).
pub const MAX_LIFTERS: u32 = 64;
/// Largest number of neighbour slots in an observation.
pub const MAX_NEIGHBOUR_SLOTS: u32 = 16;
/// Largest number of rays per lifter.
pub const MAX_RAYS: u32 = 64;
/// Largest floor side in centimetres. Partition arithmetic works in coordinates relative
/// to one lifter, and every product it forms stays within i32 only up to this size
/// (2 · 20 000² · 2 < i32::MAX), because WGSL has no portable 64-bit integers.
pub const MAX_FLOOR_CM: i32 = 20_000;

/// Sentinel values of `Brick::holder`.
pub const BRICK_ON_FLOOR: i32 = -1;
pub const BRICK_DELIVERED: i32 = -2;
/// A lifter that carries nothing, and an empty neighbour slot or pick candidate.
pub const NONE: i32 = -1;

/// Discrete actions (DESIGN §2.3). The paper's four moves; `STAY` exists only when the
/// scenario enables it.
pub const ACTION_FORWARD: u32 = 0; // +y
pub const ACTION_BACKWARD: u32 = 1; // -y
pub const ACTION_LEFT: u32 = 2; // -x
pub const ACTION_RIGHT: u32 = 3; // +x
pub const ACTION_STAY: u32 = 4;

/// Ray-perception tags, in the order of the one-hot in each ray's slot.
pub const TAG_OBSTACLE: u32 = 0; // walls, racks, pillars
pub const TAG_MACHINE: u32 = 1; // heavy machinery and moving machines
pub const TAG_LIFTER: u32 = 2;
pub const TAG_HUMAN: u32 = 3;
pub const TAG_TRUCK: u32 = 4;
pub const TAG_BRICK: u32 = 5;
pub const RAY_TAGS: u32 = 6;
/// Floats per ray: the tag one-hot, a miss flag, the hit fraction (ML-Agents'
/// RayPerceptionSensor layout).
pub const RAY_STRIDE: u32 = RAY_TAGS + 2;

/// Kinds of static box.
pub const BOX_OBSTACLE: u32 = 0;
pub const BOX_HEAVY_MACHINE: u32 = 1;

/// Observation layout (DESIGN §2.8), offsets into one lifter's vector.
/// See `docs/observations.md` for the meaning of every element.
pub const OBS_SELF: u32 = 0; // x, y, vx, vy, carrying, active
pub const OBS_SELF_LEN: u32 = 6;
pub const OBS_GOAL: u32 = OBS_SELF + OBS_SELF_LEN; // ux, uy, distance, no_goal
pub const OBS_GOAL_LEN: u32 = 4;
pub const OBS_CELL: u32 = OBS_GOAL + OBS_GOAL_LEN; // centroid dx, dy, area fraction
pub const OBS_CELL_LEN: u32 = 3;
pub const OBS_NEIGHBOURS: u32 = OBS_CELL + OBS_CELL_LEN; // K × (dx, dy, carrying, present)
pub const OBS_NEIGHBOUR_STRIDE: u32 = 4;

/// Length of one lifter's observation for `k` neighbour slots and `rays` rays.
pub const fn obs_len(k: u32, rays: u32) -> u32 {
    OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * k + RAY_STRIDE * rays
}

/// Bits of a lifter's per-step collision mask (`StepEvents::collisions`).
pub const HIT_WALL: u32 = 1;
pub const HIT_OBSTACLE: u32 = 2;
pub const HIT_MACHINE: u32 = 4;
pub const HIT_TRUCK: u32 = 8;
pub const HIT_HUMAN: u32 = 16;
pub const HIT_LIFTER: u32 = 32;

/// RNG streams: the last-but-one word of every draw, so that no two uses of randomness
/// ever share a sequence.
pub const STREAM_RESET_LIFTER: u32 = 1;
pub const STREAM_RESET_HUMAN: u32 = 2;
pub const STREAM_RESET_MACHINE: u32 = 3;
pub const STREAM_RESET_BRICKS: u32 = 4;
pub const STREAM_HUMAN_PAUSE: u32 = 5;
pub const STREAM_FAULT: u32 = 6;
pub const STREAM_RANDOM_ACTION: u32 = 7;
pub const STREAM_LAYOUT: u32 = 8;
pub const STREAM_TEST: u32 = 9;

/// Every constant above that a shader needs, as (name, WGSL type, value).
pub fn wgsl_constants() -> Vec<(&'static str, &'static str, String)> {
    let u = |n: &'static str, v: u32| (n, "u32", format!("{v}u"));
    let i = |n: &'static str, v: i32| (n, "i32", format!("{v}i"));
    vec![
        u("MAX_LIFTERS", MAX_LIFTERS),
        u("MAX_NEIGHBOUR_SLOTS", MAX_NEIGHBOUR_SLOTS),
        u("MAX_RAYS", MAX_RAYS),
        i("BRICK_ON_FLOOR", BRICK_ON_FLOOR),
        i("BRICK_DELIVERED", BRICK_DELIVERED),
        i("NONE", NONE),
        u("ACTION_FORWARD", ACTION_FORWARD),
        u("ACTION_BACKWARD", ACTION_BACKWARD),
        u("ACTION_LEFT", ACTION_LEFT),
        u("ACTION_RIGHT", ACTION_RIGHT),
        u("ACTION_STAY", ACTION_STAY),
        u("TAG_OBSTACLE", TAG_OBSTACLE),
        u("TAG_MACHINE", TAG_MACHINE),
        u("TAG_LIFTER", TAG_LIFTER),
        u("TAG_HUMAN", TAG_HUMAN),
        u("TAG_TRUCK", TAG_TRUCK),
        u("TAG_BRICK", TAG_BRICK),
        u("RAY_TAGS", RAY_TAGS),
        u("RAY_STRIDE", RAY_STRIDE),
        u("BOX_OBSTACLE", BOX_OBSTACLE),
        u("BOX_HEAVY_MACHINE", BOX_HEAVY_MACHINE),
        u("OBS_SELF", OBS_SELF),
        u("OBS_GOAL", OBS_GOAL),
        u("OBS_CELL", OBS_CELL),
        u("OBS_NEIGHBOURS", OBS_NEIGHBOURS),
        u("OBS_NEIGHBOUR_STRIDE", OBS_NEIGHBOUR_STRIDE),
        u("HIT_WALL", HIT_WALL),
        u("HIT_OBSTACLE", HIT_OBSTACLE),
        u("HIT_MACHINE", HIT_MACHINE),
        u("HIT_TRUCK", HIT_TRUCK),
        u("HIT_HUMAN", HIT_HUMAN),
        u("HIT_LIFTER", HIT_LIFTER),
        u("STREAM_RESET_LIFTER", STREAM_RESET_LIFTER),
        u("STREAM_RESET_HUMAN", STREAM_RESET_HUMAN),
        u("STREAM_RESET_MACHINE", STREAM_RESET_MACHINE),
        u("STREAM_RESET_BRICKS", STREAM_RESET_BRICKS),
        u("STREAM_HUMAN_PAUSE", STREAM_HUMAN_PAUSE),
        u("STREAM_FAULT", STREAM_FAULT),
        u("STREAM_RANDOM_ACTION", STREAM_RANDOM_ACTION),
        u("NO_HIT", crate::rays::NO_HIT),
        ("FAR", "f32", format!("{:e}f", crate::rays::FAR)),
        u("MAX_CELL_VERTICES", crate::partition::MAX_CELL_VERTICES as u32),
    ]
}
