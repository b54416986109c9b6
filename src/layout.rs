//! The one definition of every struct that crosses between the CPU and the GPU.
//!
//! Each struct is declared once, through [`gpu_struct!`], which emits the `#[repr(C)]`
//! Pod type, a compile-time size assert and the matching WGSL declaration. Every field is
//! a 4-byte scalar or an array of them, so the C layout and WGSL's storage-buffer layout
//! coincide (no vec2/vec3 alignment surprises); `kernels-tests` parses the generated
//! WGSL with naga and checks every member offset against the Rust one anyway.

use bytemuck::{Pod, Zeroable};

/// The WGSL name of a field type.
pub trait WgslType {
    fn wgsl() -> String;
}
impl WgslType for i32 {
    fn wgsl() -> String {
        "i32".into()
    }
}
impl WgslType for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}
impl WgslType for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
}
impl<T: WgslType, const N: usize> WgslType for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {N}>", T::wgsl())
    }
}

/// A struct shared with the shaders.
pub trait GpuStruct: Pod {
    const NAME: &'static str;
    /// (field name, WGSL type, byte offset in the Rust layout).
    fn fields() -> Vec<(&'static str, String, usize)>;
    fn wgsl() -> String {
        let body: String =
            Self::fields().iter().map(|(n, t, _)| format!("    {}: {t},\n", wgsl_ident(n))).collect();
        format!("struct {} {{\n{body}}}\n", Self::NAME)
    }
}

/// WGSL's keywords and reserved words (WGSL specification, "Keyword and Token Summary").
/// naga rejects them as identifiers, and two of our field names (`Health::active`,
/// `Walk::target`) are among them.
const WGSL_RESERVED: &str = "alias break case const const_assert continue continuing default diagnostic \
    discard else enable false fn for if let loop override requires return struct switch true var while \
    NULL Self abstract active alignas alignof as asm asm_fragment async attribute auto await become cast \
    catch class co_await co_return co_yield coherent column_major common compile compile_fragment concept \
    const_cast consteval constexpr constinit crate debugger decltype delete demote demote_to_helper do \
    dynamic_cast enum explicit export extends extern external fallthrough filter final finally friend from \
    fxgroup get goto groupshared highp impl implements import inline instanceof interface layout lowp macro \
    macro_rules match mediump meta mod module move mut mutable namespace new nil noexcept noinline \
    nointerpolation non_coherent noncoherent noperspective null nullptr of operator package packoffset \
    partition pass patch pixelfragment precise precision premerge priv protected pub public readonly ref \
    regardless register reinterpret_cast require resource restrict self set shared sizeof smooth snorm \
    static static_assert static_cast std subroutine super target template this thread_local throw trait try \
    type typedef typeid typename typeof union unless unorm unsafe unsized use using varying virtual \
    volatile wgsl where with writeonly yield";

/// The WGSL name of a Rust field: the same, with a trailing underscore when the Rust name
/// is reserved in WGSL (`active` is `active_` in the shaders).
pub fn wgsl_ident(name: &str) -> String {
    if WGSL_RESERVED.split_whitespace().any(|w| w == name) { format!("{name}_") } else { name.to_string() }
}

macro_rules! gpu_struct {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)? } size $size:expr;) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
        pub struct $name { $($(#[$fmeta])* pub $field: $ty),* }
        const _: () = assert!(std::mem::size_of::<$name>() == $size, concat!("size of ", stringify!($name)));
        impl GpuStruct for $name {
            const NAME: &'static str = stringify!($name);
            fn fields() -> Vec<(&'static str, String, usize)> {
                vec![$((stringify!($field), <$ty as WgslType>::wgsl(), std::mem::offset_of!($name, $field))),*]
            }
        }
    };
}

gpu_struct! {
    /// A point or displacement in centimetres.
    pub struct Vec2i { pub x: i32, pub y: i32 }
    size 8;
}

gpu_struct! {
    /// A static axis-aligned box: rack, pillar or heavy machine. Half-open is never used:
    /// the box covers x0..=x1 × y0..=y1 and a circle overlaps it when the squared distance
    /// from its centre to the box is below r².
    pub struct StaticBox { pub x0: i32, pub y0: i32, pub x1: i32, pub y1: i32, pub kind: u32 }
    size 20;
}

gpu_struct! {
    /// A truck body (a collision box) and its drop zone, a band in front of the loading
    /// edge: a loaded lifter whose centre is inside the zone delivers its brick.
    pub struct Truck {
        pub x0: i32, pub y0: i32, pub x1: i32, pub y1: i32,
        pub zone_x0: i32, pub zone_y0: i32, pub zone_x1: i32, pub zone_y1: i32,
    }
    size 32;
}

gpu_struct! {
    /// A moving machine: a w × h box whose lower-left corner shuttles between a and b
    /// (an axis-aligned segment of `length` cm) at `speed` cm per step.
    pub struct MachinePath {
        pub w: i32, pub h: i32, pub ax: i32, pub ay: i32, pub bx: i32, pub by: i32,
        pub length: i32, pub speed: i32,
    }
    size 32;
}

gpu_struct! {
    /// A human's closed waypoint loop: `count` entries of the waypoint table from `first`.
    pub struct HumanRoute { pub first: u32, pub count: u32 }
    size 8;
}

gpu_struct! {
    /// "Lifter `lifter` fails at episode step `step`", repaired `repair_after` steps later
    /// (0: never).
    pub struct ScheduledFault { pub lifter: u32, pub step: u32, pub repair_after: u32 }
    size 12;
}

gpu_struct! {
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
    }
    size 160;
}

gpu_struct! {
    /// A lifter's operating state. `repair_at` is the episode step at which a failed
    /// lifter comes back (0: it does not).
    pub struct Health { pub active: u32, pub repair_at: u32 }
    size 8;
}

gpu_struct! {
    /// What happened to one lifter in the last step. `collisions` is a mask of `HIT_*`.
    pub struct StepEvents { pub collisions: u32, pub picked: u32, pub dropped: u32, pub bonus: u32 }
    size 16;
}

gpu_struct! {
    /// A lifter's event counters since the vector environment was created.
    pub struct EventTotals {
        pub wall: u32, pub obstacle: u32, pub machine: u32, pub truck: u32,
        pub human: u32, pub lifter: u32, pub picks: u32, pub drops: u32,
    }
    size 32;
}

gpu_struct! {
    /// Where a human is on its loop: the waypoint it walks to, and how many more steps it
    /// stands still.
    pub struct Walk { pub target: u32, pub pause: u32 }
    size 8;
}

gpu_struct! {
    /// A moving machine's progress along its segment, in cm from `a`, and its direction
    /// (+1 towards b, -1 towards a).
    pub struct Shuttle { pub offset: i32, pub dir: i32 }
    size 8;
}

gpu_struct! {
    /// One brick: where it lies and who holds it (`BRICK_ON_FLOOR`, `BRICK_DELIVERED`, or
    /// the index of the lifter carrying it).
    pub struct Brick { pub x: i32, pub y: i32, pub holder: i32 }
    size 12;
}

gpu_struct! {
    /// A lifter's partition cell, for observations: centroid and area (cm, cm²).
    pub struct CellStats { pub cx: f32, pub cy: f32, pub area: f32 }
    size 12;
}

gpu_struct! {
    /// The per-factory clock. `done` is 1 for the step that ended an episode (the factory
    /// has already been reset in place when it is read).
    pub struct Clock { pub step: u32, pub episode: u32, pub collection_delivered: u32, pub done: u32 }
    size 16;
}

gpu_struct! {
    /// Per-factory brick accounting since the vector environment was created:
    /// spawned = delivered + on the floor + carried + retired, always.
    pub struct FactoryStats {
        pub spawned: u32, pub delivered: u32, pub collections: u32, pub retired: u32,
        pub episodes: u32,
    }
    size 20;
}

gpu_struct! {
    /// GPU only: which factories a dispatch covers. Every per-factory buffer of the GPU
    /// path holds one chunk of factories (so that no binding exceeds the adapter's limit);
    /// the counter RNG still keys on the global factory index `first_factory + local`.
    /// Padded to 16 bytes because it is a uniform.
    pub struct ChunkInfo { pub first_factory: u32, pub factories: u32, pub _pad0: u32, pub _pad1: u32 }
    size 16;
}

gpu_struct! {
    /// GPU only: what `advance_clock` asks `reset_factories` to do in a factory this step.
    /// `reset`: restart the episode (lifters, humans, machines); `spawns`: how many
    /// collections were spawned (0, 1, or 2 when a collection completed in the step that
    /// ended the episode) — the bricks are laid out once, by the last of them, keyed on
    /// the clock's episode and `step`.
    pub struct ResetRequest { pub reset: u32, pub spawns: u32, pub step: u32 }
    size 12;
}

/// Every shared struct's WGSL declaration, in dependency order.
pub fn wgsl_structs() -> String {
    [
        Vec2i::wgsl(),
        StaticBox::wgsl(),
        Truck::wgsl(),
        MachinePath::wgsl(),
        HumanRoute::wgsl(),
        ScheduledFault::wgsl(),
        Params::wgsl(),
        Health::wgsl(),
        StepEvents::wgsl(),
        EventTotals::wgsl(),
        Walk::wgsl(),
        Shuttle::wgsl(),
        Brick::wgsl(),
        CellStats::wgsl(),
        Clock::wgsl(),
        FactoryStats::wgsl(),
        ChunkInfo::wgsl(),
        ResetRequest::wgsl(),
    ]
    .join("\n")
}

/// Every shared struct's (name, fields with Rust offsets, Rust size), for layout checks.
pub fn rust_layouts() -> Vec<(&'static str, Vec<(&'static str, String, usize)>, usize)> {
    fn one<T: GpuStruct>() -> (&'static str, Vec<(&'static str, String, usize)>, usize) {
        (T::NAME, T::fields(), std::mem::size_of::<T>())
    }
    vec![
        one::<Vec2i>(),
        one::<StaticBox>(),
        one::<Truck>(),
        one::<MachinePath>(),
        one::<HumanRoute>(),
        one::<ScheduledFault>(),
        one::<Params>(),
        one::<Health>(),
        one::<StepEvents>(),
        one::<EventTotals>(),
        one::<Walk>(),
        one::<Shuttle>(),
        one::<Brick>(),
        one::<CellStats>(),
        one::<Clock>(),
        one::<FactoryStats>(),
        one::<ChunkInfo>(),
        one::<ResetRequest>(),
    ]
}

/// The generated part of every shader: constants and structs.
pub fn wgsl_prelude() -> String {
    let consts: String = crate::consts::wgsl_constants()
        .into_iter()
        .map(|(n, t, v)| format!("const {n}: {t} = {v};\n"))
        .collect();
    format!("// Generated from src/consts.rs and src/layout.rs. Do not edit.\n{consts}\n{}", wgsl_structs())
}
