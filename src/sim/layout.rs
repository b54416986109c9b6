//! The one definition of every struct that both paths share, and that crosses between
//! the CPU and the GPU.
//!
//! Each struct is declared once, in the `shared_structs!` invocation below, which emits
//! the `#[repr(C)]` Pod type, a compile-time size assert and its field table ([`Element`]),
//! and lists it in [`structs`]. Every field is one 4-byte scalar, so the C layout and
//! WGSL's storage-buffer layout coincide (no vec2/vec3 alignment surprises); the GPU path
//! writes the WGSL declarations from these tables, and `kernels-tests` parses them with
//! naga and checks every member offset against the Rust one anyway.

use crate::sim::consts::{
    BOUNDS_END_BITS, BOUNDS_END_MASK, HIT_HUMAN, HIT_LIFTER, HIT_MACHINE, HIT_OBSTACLE, HIT_TRUCK, HIT_WALL,
};
use bytemuck::{Pod, Zeroable};

/// The type of one 4-byte word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    I32,
    U32,
    F32,
}

/// What one element of a shared array is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Scalar(Scalar),
    /// Four scalars that the GPU loads as one vector (ray directions).
    Vec4(Scalar),
    /// A shared struct, by name.
    Struct(&'static str),
}

/// A type that can be an element of a shared array.
pub trait Element: Pod + Default {
    const SHAPE: Shape;
    /// Every 4-byte word: (field name, "" for a bare scalar; its scalar type; byte offset).
    fn words() -> Vec<(&'static str, Scalar, usize)>;
}

macro_rules! scalar_element {
    ($($ty:ty => $scalar:ident),*) => {$(
        impl Element for $ty {
            const SHAPE: Shape = Shape::Scalar(Scalar::$scalar);
            fn words() -> Vec<(&'static str, Scalar, usize)> {
                vec![("", Scalar::$scalar, 0)]
            }
        }
    )*};
}
scalar_element!(i32 => I32, u32 => U32, f32 => F32);

impl Element for [f32; 4] {
    const SHAPE: Shape = Shape::Vec4(Scalar::F32);
    fn words() -> Vec<(&'static str, Scalar, usize)> {
        (0..4).map(|k| (["x", "y", "z", "w"][k], Scalar::F32, 4 * k)).collect()
    }
}

/// The scalar type of a struct field.
pub trait ScalarField {
    const SCALAR: Scalar;
}
impl ScalarField for i32 {
    const SCALAR: Scalar = Scalar::I32;
}
impl ScalarField for u32 {
    const SCALAR: Scalar = Scalar::U32;
}
impl ScalarField for f32 {
    const SCALAR: Scalar = Scalar::F32;
}

/// A shared struct's layout: name, fields (name, scalar, byte offset) and size.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StructLayout {
    pub name: &'static str,
    pub fields: Vec<(&'static str, Scalar, usize)>,
    pub size: usize,
}

macro_rules! shared_structs {
    ($($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)? } size $size:expr;)*) => {
        $(
            $(#[$meta])*
            #[repr(C)]
            #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
            pub struct $name { $($(#[$fmeta])* pub $field: $ty),* }
            const _: () = assert!(std::mem::size_of::<$name>() == $size, concat!("size of ", stringify!($name)));
            impl Element for $name {
                const SHAPE: Shape = Shape::Struct(stringify!($name));
                fn words() -> Vec<(&'static str, Scalar, usize)> {
                    vec![$((stringify!($field), <$ty as ScalarField>::SCALAR, std::mem::offset_of!($name, $field))),*]
                }
            }
        )*
        /// Every shared struct, in declaration order (each uses only scalars, so any order
        /// is a valid WGSL declaration order).
        pub fn structs() -> Vec<StructLayout> {
            vec![$(StructLayout { name: stringify!($name), fields: <$name as Element>::words(), size: std::mem::size_of::<$name>() }),*]
        }
    };
}

shared_structs! {
    /// A point or displacement in centimetres.
    pub struct Vec2i { pub x: i32, pub y: i32 }
    size 8;

    /// A static axis-aligned box: rack, pillar or heavy machine. Half-open is never used:
    /// the box covers x0..=x1 × y0..=y1 and a circle overlaps it when the squared distance
    /// from its centre to the box is below r².
    pub struct StaticBox { pub x0: i32, pub y0: i32, pub x1: i32, pub y1: i32, pub kind: u32 }
    size 20;

    /// A truck body (a collision box) and its drop zone, a band in front of the loading
    /// edge: a loaded lifter whose centre is inside the zone delivers its brick.
    pub struct Truck {
        pub x0: i32, pub y0: i32, pub x1: i32, pub y1: i32,
        pub zone_x0: i32, pub zone_y0: i32, pub zone_x1: i32, pub zone_y1: i32,
    }
    size 32;

    /// A moving machine: a w × h box whose lower-left corner shuttles between a and b
    /// (an axis-aligned segment of `length` cm) at `speed` cm per step.
    pub struct MachinePath {
        pub w: i32, pub h: i32, pub ax: i32, pub ay: i32, pub bx: i32, pub by: i32,
        pub length: i32, pub speed: i32,
    }
    size 32;

    /// A human's closed waypoint loop: `count` entries of the waypoint table from `first`.
    pub struct HumanRoute { pub first: u32, pub count: u32 }
    size 8;

    /// "Lifter `lifter` fails at episode step `step`", repaired `repair_after` steps later
    /// (0: never).
    pub struct ScheduledFault { pub lifter: u32, pub step: u32, pub repair_after: u32 }
    size 12;

    /// Everything about a scenario that is a single number, as both paths read it.
    pub struct Params {
        pub floor_w: i32,
        pub floor_h: i32,
        pub lifter_radius: i32,
        pub lifter_speed: i32,
        pub human_radius: i32,
        pub human_speed: i32,
        pub brick_half: i32,
        pub pick_reach: i32,
        pub lifters: u32,
        pub humans: u32,
        pub machines: u32,
        pub boxes: u32,
        pub trucks: u32,
        pub bricks: u32,
        pub stock_slots: u32,
        pub scheduled_faults: u32,
        pub max_steps: u32,
        pub neighbour_slots: u32,
        pub rays: u32,
        pub ray_length: i32,
        pub obs_len: u32,
        pub partitions: u32,
        pub stay_action: u32,
        pub continuous: u32,
        pub spawn_jitter: i32,
        pub human_pause_threshold: u32,
        pub human_pause_min: u32,
        pub human_pause_max: u32,
        pub fault_threshold: u32,
        pub repair_steps: u32,
        pub seed: u32,
        pub factories: u32,
        pub reward_wall: f32,
        pub reward_lifter: f32,
        pub reward_human: f32,
        pub reward_truck: f32,
        pub reward_obstacle: f32,
        pub reward_pick: f32,
        pub reward_drop: f32,
        pub reward_collection: f32,
        pub decision_period: u32,
        pub yield_patience: u32,
        /// 1: a collision's penalty is charged when its contact begins
        /// (`CollisionPenalty::PerContact`); 0: on every blocked step.
        pub per_contact: u32,
        /// 1: a delivered brick goes back on the floor where it was picked up
        /// (`Restock::OnDelivery`); 0: a new collection comes when one is delivered.
        pub restock_on_delivery: u32,
    }
    size 176;

    /// A lifter's operating state. `repair_at` is the episode step at which a failed
    /// lifter comes back (0: it does not).
    pub struct Health { pub active: u32, pub repair_at: u32 }
    size 8;

    /// What happened to one lifter in the last step. `collisions` is the `HIT_*` mask of
    /// what blocked its move; `contacts` the part of it that did not block the step before
    /// (contacts that began this step).
    pub struct StepEvents { pub collisions: u32, pub picked: u32, pub dropped: u32, pub bonus: u32, pub contacts: u32 }
    size 20;

    /// A lifter's event counters since the vector environment was created: blocked steps
    /// by what blocked them (`wall` … `lifter`), picks and drops, and contacts begun by
    /// kind (`contact_*`, as `StepEvents::contacts`).
    pub struct EventTotals {
        pub wall: u32, pub obstacle: u32, pub machine: u32, pub truck: u32,
        pub human: u32, pub lifter: u32, pub picks: u32, pub drops: u32,
        pub contact_wall: u32, pub contact_obstacle: u32, pub contact_machine: u32, pub contact_truck: u32,
        pub contact_human: u32, pub contact_lifter: u32,
    }
    size 56;

    /// Where a human is on its loop: the waypoint it walks to, how many more steps it
    /// stands still, and how many steps it has waited for a lifter in its way.
    pub struct Walk { pub target: u32, pub pause: u32, pub waited: u32 }
    size 12;

    /// A moving machine's progress along its segment, in cm from `a`, its direction (+1
    /// towards b, -1 towards a), and how many steps it has waited for what is in its way.
    pub struct Shuttle { pub offset: i32, pub dir: i32, pub waited: u32 }
    size 12;

    /// One brick: where it lies and who holds it (`BRICK_ON_FLOOR`, `BRICK_DELIVERED`, or
    /// the index of the lifter carrying it).
    pub struct Brick { pub x: i32, pub y: i32, pub holder: i32 }
    size 12;

    /// A box (centres, inclusive) holding every floor brick of a group of `BRICK_GROUP`
    /// consecutive bricks, so that a rule scanning bricks can skip a group out of its
    /// reach with one test. Not always the smallest such box: it is set exactly when a
    /// collection is laid out and only grows after that (a failing lifter drops its brick
    /// where it stands), while picked and delivered bricks stay inside it. Each axis is
    /// one word, its low end in the low `BOUNDS_END_BITS` bits and its high end above
    /// (floor coordinates are never negative and fit), so that a kernel's test on one
    /// axis loads one word. Empty: x's low end above its high end.
    pub struct BrickBounds { pub x: u32, pub y: u32 }
    size 8;

    /// A lifter's partition cell, for observations: centroid and area (cm, cm²).
    pub struct CellStats { pub cx: f32, pub cy: f32, pub area: f32 }
    size 12;

    /// The per-factory clock. `done` is 1 for the step that ended an episode (the factory
    /// has already been reset in place when it is read).
    pub struct Clock { pub step: u32, pub episode: u32, pub collection_delivered: u32, pub done: u32 }
    size 16;

    /// Per-factory brick accounting since the vector environment was created:
    /// spawned = delivered + on the floor + carried + retired, always.
    pub struct FactoryStats {
        pub spawned: u32, pub delivered: u32, pub collections: u32, pub retired: u32,
        pub episodes: u32,
    }
    size 20;

    /// Which factories a GPU dispatch covers. Every per-factory buffer of the GPU
    /// path holds one chunk of factories (so that no binding exceeds the adapter's limit);
    /// the counter RNG still keys on the global factory index `first_factory + local`.
    /// Padded to 16 bytes because it is a uniform.
    pub struct ChunkInfo { pub first_factory: u32, pub factories: u32, pub _pad0: u32, pub _pad1: u32 }
    size 16;

    /// What `advance_clock` asks `reset_factories` to do in a factory this step.
    /// `reset`: restart the episode (lifters, humans, machines); `spawns`: how many
    /// collections were spawned (0, 1, or 2 when a collection completed in the step that
    /// ended the episode) — the bricks are laid out once, by the last of them, keyed on
    /// the clock's episode and `step`.
    pub struct ResetRequest { pub reset: u32, pub spawns: u32, pub step: u32 }
    size 12;
}

/// The `HIT_*` bits in the order `EventTotals` counts them.
pub const HIT_KINDS: [u32; 6] = [HIT_WALL, HIT_OBSTACLE, HIT_MACHINE, HIT_TRUCK, HIT_HUMAN, HIT_LIFTER];

impl EventTotals {
    /// Counts one step: `blocked`, the `HIT_*` mask of what blocked the move, and
    /// `began`, the contacts of it that began.
    pub fn count_collisions(&mut self, blocked: u32, began: u32) {
        let kinds = [
            (&mut self.wall, &mut self.contact_wall),
            (&mut self.obstacle, &mut self.contact_obstacle),
            (&mut self.machine, &mut self.contact_machine),
            (&mut self.truck, &mut self.contact_truck),
            (&mut self.human, &mut self.contact_human),
            (&mut self.lifter, &mut self.contact_lifter),
        ];
        for ((steps, contacts), bit) in kinds.into_iter().zip(HIT_KINDS) {
            *steps += (blocked & bit != 0) as u32;
            *contacts += (began & bit != 0) as u32;
        }
    }

    /// Blocked steps by kind, in `HIT_KINDS` order.
    pub fn blocked_steps(&self) -> [u32; 6] {
        [self.wall, self.obstacle, self.machine, self.truck, self.human, self.lifter]
    }

    /// Contacts begun by kind, in `HIT_KINDS` order.
    pub fn contacts(&self) -> [u32; 6] {
        [
            self.contact_wall,
            self.contact_obstacle,
            self.contact_machine,
            self.contact_truck,
            self.contact_human,
            self.contact_lifter,
        ]
    }
}

/// An axis of a `BrickBounds`: its two ends in one word.
const fn span(lo: u32, hi: u32) -> u32 {
    lo | hi << BOUNDS_END_BITS
}

impl BrickBounds {
    /// Holds nothing.
    pub const EMPTY: BrickBounds = BrickBounds { x: span(BOUNDS_END_MASK, 0), y: span(BOUNDS_END_MASK, 0) };

    pub fn x0(&self) -> i32 {
        (self.x & BOUNDS_END_MASK) as i32
    }
    pub fn x1(&self) -> i32 {
        (self.x >> BOUNDS_END_BITS) as i32
    }
    pub fn y0(&self) -> i32 {
        (self.y & BOUNDS_END_MASK) as i32
    }
    pub fn y1(&self) -> i32 {
        (self.y >> BOUNDS_END_BITS) as i32
    }

    /// Grown to hold (x, y), a point of the floor.
    pub fn extend(&mut self, x: i32, y: i32) {
        let fits = 0..=BOUNDS_END_MASK as i32;
        debug_assert!(fits.contains(&x) && fits.contains(&y), "({x}, {y}) is off any floor");
        self.x = span(self.x0().min(x) as u32, self.x1().max(x) as u32);
        self.y = span(self.y0().min(y) as u32, self.y1().max(y) as u32);
    }

    /// Whether some point of the box lies within `range` of (x, y) (exact, in i64).
    pub fn within(&self, x: i32, y: i32, range: i32) -> bool {
        let gap = |lo: i32, hi: i32, v: i32| (lo as i64 - v as i64).max(v as i64 - hi as i64).max(0);
        let (gx, gy) = (gap(self.x0(), self.x1(), x), gap(self.y0(), self.y1(), y));
        self.x0() <= self.x1() && gx * gx + gy * gy <= range as i64 * range as i64
    }
}

#[cfg(test)]
mod tests {
    use super::BrickBounds;
    use crate::sim::consts::MAX_FLOOR_CM;
    use proptest::prelude::*;

    proptest! {
        /// Packed, a group's bounds are the smallest box of the points laid in it, on any
        /// floor, and `within` is the exact distance test to that box.
        #[test]
        fn brick_bounds_hold_exactly_the_points_laid(
            points in prop::collection::vec((0..=MAX_FLOOR_CM, 0..=MAX_FLOOR_CM), 1..6),
            (x, y) in (-500..=MAX_FLOOR_CM + 500, -500..=MAX_FLOOR_CM + 500),
            range in 0..3000i32,
        ) {
            let mut b = BrickBounds::EMPTY;
            prop_assert!(!b.within(x, y, range) && !BrickBounds::EMPTY.within(0, 0, MAX_FLOOR_CM));
            for &(px, py) in &points {
                b.extend(px, py);
            }
            let (xs, ys): (Vec<i32>, Vec<i32>) = points.iter().copied().unzip();
            let (x0, x1) = (*xs.iter().min().unwrap(), *xs.iter().max().unwrap());
            let (y0, y1) = (*ys.iter().min().unwrap(), *ys.iter().max().unwrap());
            prop_assert_eq!((b.x0(), b.y0(), b.x1(), b.y1()), (x0, y0, x1, y1));
            let (gx, gy) = ((x0 - x).max(x - x1).max(0) as i64, (y0 - y).max(y - y1).max(0) as i64);
            prop_assert_eq!(b.within(x, y, range), gx * gx + gy * gy <= (range as i64).pow(2));
        }
    }
}
