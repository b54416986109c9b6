//! Every compile-time constant of the factory, in one place.
//!
//! Scenario-dependent values (floor size, radii, speeds, rewards, ...) are fields of
//! [`crate::sim::scenario::Scenario`]; what lives here is what both paths must agree on at
//! compile time: hard capacity limits, the ray-tag and action encodings, the observation
//! layout and the RNG stream identifiers. Each is declared once, through `constants!`,
//! which also lists it in [`ALL`]; the GPU path writes its WGSL declarations from that
//! list, so a shader can never drift from this file, and no constant needs a second entry.

/// A constant's value, as [`ALL`] lists it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    U32(u32),
    I32(i32),
    F32(f32),
}

macro_rules! constants {
    ($($(#[$meta:meta])* $name:ident : $ty:ident = $value:expr;)*) => {
        $($(#[$meta])* pub const $name: $ty = $value;)*
        /// Every constant of this file, by name.
        pub const ALL: &[(&str, Value)] = &[$((stringify!($name), constants!(@value $ty, $name))),*];
    };
    (@value u32, $name:ident) => { Value::U32($name) };
    (@value i32, $name:ident) => { Value::I32($name) };
    (@value f32, $name:ident) => { Value::F32($name) };
}

constants! {
    /// Largest number of lifters in one factory (docs/architecture.md#scale: must scale to at least 64).
    MAX_LIFTERS: u32 = 64;
    /// Largest number of neighbour slots in an observation.
    MAX_NEIGHBOUR_SLOTS: u32 = 16;
    /// Largest number of rays per lifter.
    MAX_RAYS: u32 = 64;
    /// Longest decision period, steps (ML-Agents allows 1..=20).
    MAX_DECISION_PERIOD: u32 = 20;
    /// Largest floor side in centimetres. Partition arithmetic works in coordinates relative
    /// to one lifter, and every product it forms stays within i32 only up to this size
    /// (2 · 20 000² · 2 < i32::MAX), because WGSL has no portable 64-bit integers.
    MAX_FLOOR_CM: i32 = 20_000;
    /// Largest lifter or human radius in centimetres; bounds `ray_circle`'s integers.
    MAX_RADIUS_CM: i32 = 500;
    /// Side of a cell of the broad-phase grids over the static solids (`SolidGrid`), cm.
    GRID_CELL: i32 = 1000;
    /// Words of a `SolidGrid` before its first cell's start: nx and ny.
    GRID_HEADER: u32 = 2;
    /// Bricks per group of `brick_bounds`: consecutive indices, which a collection lays on
    /// consecutive stock slots, so a group lies on one pallet or two.
    BRICK_GROUP: u32 = 4;
    /// `BrickBounds` packs an axis's two ends into one word: the low end in the low
    /// `BOUNDS_END_BITS` bits, the high end above (floors fit: `MAX_FLOOR_CM` < 2^16).
    BOUNDS_END_BITS: u32 = 16;
    BOUNDS_END_MASK: u32 = 0xffff;
    /// `owner` packs a group's owners into one word, a byte a brick (the first brick in
    /// the low byte), `OWNER_MASK` for a brick without one: `observe` reads a quarter of
    /// the words it would read at a word a brick.
    OWNER_BITS: u32 = 8;
    OWNER_MASK: u32 = 0xff;
    /// An `owner` word whose bricks have no owner.
    NO_OWNERS: u32 = 0xffff_ffff;

    /// Sentinel values of `Brick::holder`.
    BRICK_ON_FLOOR: i32 = -1;
    BRICK_DELIVERED: i32 = -2;
    /// A lifter that carries nothing, and an empty neighbour slot or pick candidate.
    NONE: i32 = -1;

    /// Discrete actions (docs/architecture.md#actions). The paper's four moves; `STAY` exists only when the
    /// scenario enables it.
    ACTION_FORWARD: u32 = 0; // +y
    ACTION_BACKWARD: u32 = 1; // -y
    ACTION_LEFT: u32 = 2; // -x
    ACTION_RIGHT: u32 = 3; // +x
    ACTION_STAY: u32 = 4;

    /// Ray-perception tags, in the order of the one-hot in each ray's slot.
    TAG_OBSTACLE: u32 = 0; // walls, racks, pillars
    TAG_MACHINE: u32 = 1; // heavy machinery and moving machines
    TAG_LIFTER: u32 = 2;
    TAG_HUMAN: u32 = 3;
    TAG_TRUCK: u32 = 4;
    TAG_BRICK: u32 = 5;
    RAY_TAGS: u32 = 6;
    /// Floats per ray: the tag one-hot, a miss flag, the hit fraction (ML-Agents'
    /// RayPerceptionSensor layout).
    RAY_STRIDE: u32 = RAY_TAGS + 2;

    /// Kinds of static box.
    BOX_OBSTACLE: u32 = 0;
    BOX_HEAVY_MACHINE: u32 = 1;

    /// Observation layout (docs/architecture.md#observations), offsets into one lifter's vector.
    /// See `docs/observations.md` for the meaning of every element.
    OBS_SELF: u32 = 0; // x, y, vx, vy, carrying, active
    OBS_SELF_LEN: u32 = 6;
    OBS_CARRYING: u32 = OBS_SELF + 4;
    OBS_GOAL: u32 = OBS_SELF + OBS_SELF_LEN; // ux, uy, distance, no_goal
    OBS_GOAL_LEN: u32 = 4;
    OBS_CELL: u32 = OBS_GOAL + OBS_GOAL_LEN; // centroid dx, dy, area fraction
    OBS_CELL_LEN: u32 = 3;
    OBS_NEIGHBOURS: u32 = OBS_CELL + OBS_CELL_LEN; // K × (dx, dy, carrying, present)
    OBS_NEIGHBOUR_STRIDE: u32 = 4;


    /// Bits of a lifter's per-step collision mask (`StepEvents::collisions`).
    HIT_WALL: u32 = 1;
    HIT_OBSTACLE: u32 = 2;
    HIT_MACHINE: u32 = 4;
    HIT_TRUCK: u32 = 8;
    HIT_HUMAN: u32 = 16;
    HIT_LIFTER: u32 = 32;

    /// RNG streams: the last-but-one word of every draw, so that no two uses of randomness
    /// ever share a sequence.
    STREAM_RESET_LIFTER: u32 = 1;
    STREAM_RESET_HUMAN: u32 = 2;
    STREAM_RESET_MACHINE: u32 = 3;
    STREAM_RESET_BRICKS: u32 = 4;
    STREAM_HUMAN_PAUSE: u32 = 5;
    STREAM_FAULT: u32 = 6;
    STREAM_RANDOM_ACTION: u32 = 7;
    STREAM_LAYOUT: u32 = 8;
    STREAM_TEST: u32 = 9;
    STREAM_STAGGER: u32 = 10;
    STREAM_DEMO_NOISE: u32 = 11;

    /// Fixed point of the ray directions: each component is a multiple of 1 / RAY_DIR_ONE,
    /// so that `ray_circle` decides hits in exact integers (`sim::rules::cast_rays`).
    RAY_DIR_BITS: u32 = 15;
    RAY_DIR_ONE: i32 = 1 << RAY_DIR_BITS;
    /// Fixed point of a circle hit's distance: multiples of 1 / RAY_DIST_ONE cm.
    RAY_DIST_BITS: u32 = 7;
    RAY_DIST_ONE: i32 = 1 << RAY_DIST_BITS;
    /// The WGSL `isqrt_u32`'s arguments stay below this, so that its (s + 1)² cannot wrap.
    ISQRT_U32_LIMIT: u32 = 65_535 * 65_535;
    /// A ray that hits nothing (`RayHits::tag`).
    NO_HIT: u32 = u32::MAX;
    /// Stand-in for infinity in ray tests: WGSL implementations may assume finite floats.
    FAR: f32 = 1.0e30;
    /// Vertices of a partition cell at most: the floor rectangle's four, and one more per
    /// bisector that clips it.
    MAX_CELL_VERTICES: u32 = 4 + MAX_LIFTERS;
}

// `ray_circle`'s integers stay in range. A circle is tested only within ray_length + r
// of the origin, so |m| ≤ MAX_FLOOR_CM + MAX_RADIUS_CM, and m·D, m×D ≤ |m| · |D| fit i32
// (|D| is within 2.2e-5 of RAY_DIR_ONE, so below RAY_DIR_ONE + 1); (r · RAY_DIST_ONE)²
// bounds the discriminant, which must stay below ISQRT_U32_LIMIT; and a
// distance in fixed point stays below 2²⁴, so it converts to f32 exactly.
const _: () = {
    let reach = (MAX_FLOOR_CM + MAX_RADIUS_CM) as i64;
    assert!(reach * (RAY_DIR_ONE as i64 + 1) <= i32::MAX as i64);
    assert!((MAX_RADIUS_CM as i64 * RAY_DIST_ONE as i64).pow(2) < ISQRT_U32_LIMIT as i64);
    assert!(reach * (RAY_DIST_ONE as i64) < 1 << 24);
    assert!(RAY_DIST_BITS <= RAY_DIR_BITS);
};

const _: () = assert!(MAX_FLOOR_CM as u32 <= BOUNDS_END_MASK && BOUNDS_END_MASK == (1 << BOUNDS_END_BITS) - 1);

const _: () = assert!(
    BRICK_GROUP * OWNER_BITS == 32
        && OWNER_MASK == (1 << OWNER_BITS) - 1
        && MAX_LIFTERS < OWNER_MASK
        && NO_OWNERS == u32::MAX
);

// `choose_picks`' shader marks a group's bricks in one u32 (its lanes loop over set bits).
const _: () = assert!(BRICK_GROUP <= 32);

/// Length of one lifter's observation for `k` neighbour slots and `rays` rays.
pub const fn obs_len(k: u32, rays: u32) -> u32 {
    OBS_NEIGHBOURS + OBS_NEIGHBOUR_STRIDE * k + RAY_STRIDE * rays
}
