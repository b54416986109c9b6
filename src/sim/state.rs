//! The simulated state of F factories, struct-of-arrays by component: every array is
//! indexed `factory * stride + item`, exactly as the GPU buffers of the same names are.
//!
//! The layout is written once, in the `state!` table below: a field's name, its element
//! type, how many elements one factory has ([`Per`]) and its initial value. From that one
//! table come [`World`], the per-factory views the rules work on ([`FactoryMut`],
//! [`FactoryRef`]), the parallel split over factories, and [`Field`], through which the GPU
//! path makes a buffer per field and the kernel tests name what differs. Adding a field is
//! one line here (plus the rule that uses it); every `match` over [`Field`] or [`Per`] is
//! exhaustive, so a forgotten case is a compile error.

use crate::sim::consts::{BRICK_DELIVERED, BRICK_GROUP, BRICK_ON_FLOOR, NO_OWNERS, NONE};
use crate::sim::layout::*;
use crate::sim::scenario::Scenario;

/// Sizes of one factory's arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    pub factories: usize,
    pub lifters: usize,
    pub humans: usize,
    pub machines: usize,
    pub bricks: usize,
    /// Groups of `BRICK_GROUP` bricks (the last one possibly short).
    pub brick_groups: usize,
    pub slots: usize,
    pub obs: usize,
    /// u32 words of action per lifter: 1 (discrete) or 2 (continuous, f32 bits).
    pub action_words: usize,
}

impl Dims {
    pub fn new(s: &Scenario, factories: usize) -> Self {
        let p = &s.params;
        Dims {
            factories,
            lifters: p.lifters as usize,
            humans: p.humans as usize,
            machines: p.machines as usize,
            bricks: p.bricks as usize,
            brick_groups: p.bricks.div_ceil(BRICK_GROUP) as usize,
            slots: p.neighbour_slots as usize,
            obs: p.obs_len as usize,
            action_words: if p.continuous != 0 { 2 } else { 1 },
        }
    }

    /// Bytes of state one factory holds, every field together.
    pub fn state_bytes_per_factory(&self) -> usize {
        Field::ALL.iter().map(|f| f.bytes_per_factory(self)).sum()
    }
}

/// How many elements of a field one factory has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Per {
    Lifter,
    /// `slots` per lifter, lifter-major.
    NeighbourSlot,
    Human,
    Machine,
    Brick,
    /// One per group of `BRICK_GROUP` consecutive bricks.
    BrickGroup,
    /// Exactly one: the factory's own record.
    Factory,
    /// `obs` floats per lifter, lifter-major.
    ObsFloat,
    /// `action_words` per lifter, lifter-major.
    ActionWord,
}

impl Per {
    /// Elements one factory uses.
    pub fn used(self, d: &Dims) -> usize {
        match self {
            Per::Lifter => d.lifters,
            Per::NeighbourSlot => d.lifters * d.slots,
            Per::Human => d.humans,
            Per::Machine => d.machines,
            Per::Brick => d.bricks,
            Per::BrickGroup => d.brick_groups,
            Per::Factory => 1,
            Per::ObsFloat => d.lifters * d.obs,
            Per::ActionWord => d.lifters * d.action_words,
        }
    }

    /// Elements one factory occupies: what it uses, but at least one, so that a kind with
    /// no entities (a factory without machines) still has an element per factory, as a GPU
    /// binding must.
    pub fn stride(self, d: &Dims) -> usize {
        self.used(d).max(1)
    }
}

/// `&'a mut T` for a field with one element per factory, `&'a mut [T]` otherwise.
macro_rules! factory_mut {
    ($a:lifetime, Factory, $ty:ty) => { &$a mut $ty };
    ($a:lifetime, $per:ident, $ty:ty) => { &$a mut [$ty] };
}

/// `&'a T` for a field with one element per factory, `&'a [T]` otherwise.
macro_rules! factory_ref {
    ($a:lifetime, Factory, $ty:ty) => { &$a $ty };
    ($a:lifetime, $per:ident, $ty:ty) => { &$a [$ty] };
}

/// One factory's part of a slice: the element itself for a one-per-factory field, the
/// used elements otherwise.
macro_rules! one_factory {
    (Factory, $slice:expr, $used:expr) => {
        &mut $slice[0]
    };
    ($per:ident, $slice:expr, $used:expr) => {
        &mut $slice[..$used]
    };
    (ref Factory, $slice:expr, $used:expr) => {
        &$slice[0]
    };
    (ref $per:ident, $slice:expr, $used:expr) => {
        &$slice[..$used]
    };
}

macro_rules! state {
    ($($(#[$meta:meta])* $variant:ident $field:ident : $ty:ty, per $per:ident $(, init $init:expr)?;)*) => {
        /// One field of the state: a [`World`] array, and a GPU buffer of the same name.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Field {
            $($variant),*
        }

        impl Field {
            /// Every field, in table order.
            pub const ALL: &'static [Field] = &[$(Field::$variant),*];

            /// The [`World`] field's name (the WGSL global's, too).
            pub fn name(self) -> &'static str {
                match self {
                    $(Field::$variant => stringify!($field)),*
                }
            }

            pub fn per(self) -> Per {
                match self {
                    $(Field::$variant => Per::$per),*
                }
            }

            pub fn shape(self) -> Shape {
                match self {
                    $(Field::$variant => <$ty as Element>::SHAPE),*
                }
            }

            /// Bytes of one element.
            pub fn element_bytes(self) -> usize {
                match self {
                    $(Field::$variant => std::mem::size_of::<$ty>()),*
                }
            }

            /// (name, scalar type, byte offset) of each 4-byte word of one element.
            pub fn words(self) -> Vec<(&'static str, Scalar, usize)> {
                match self {
                    $(Field::$variant => <$ty as Element>::words()),*
                }
            }

            /// Bytes one factory occupies.
            pub fn bytes_per_factory(self, d: &Dims) -> usize {
                self.per().stride(d) * self.element_bytes()
            }
        }

        /// All dynamic state. Fields marked "scratch" carry values between the rules of one
        /// step and mean nothing between steps.
        #[derive(Clone, Debug, PartialEq)]
        pub struct World {
            pub dims: Dims,
            /// The index, among all factories, of this world's factory 0: nonzero for one
            /// factory taken out of a larger world ([`World::one`]). The counter RNG keys on
            /// it, so the copy steps exactly as the original would.
            pub first_factory: u32,
            $($(#[$meta])* pub $field: Vec<$ty>,)*
        }

        /// One factory's part of [`World`], what the rules operate on.
        pub struct FactoryMut<'a> {
            /// The factory's index in the world.
            pub f: u32,
            $(pub $field: factory_mut!('a, $per, $ty),)*
        }

        /// One factory's part of [`World`], read-only (policies, pictures).
        pub struct FactoryRef<'a> {
            pub f: u32,
            $(pub $field: factory_ref!('a, $per, $ty),)*
        }

        /// A run of consecutive factories' slices, split in halves to run in parallel.
        struct Factories<'a> {
            first: usize,
            count: usize,
            dims: Dims,
            $($field: &'a mut [$ty],)*
        }

        impl World {
            /// Zeroed state; the first `reset_factories` puts every factory at the start of
            /// an episode.
            pub fn new(s: &Scenario, factories: usize) -> Self {
                let dims = Dims::new(s, factories);
                World {
                    dims,
                    first_factory: 0,
                    $($field: vec![state!(@init $ty $(, $init)?); factories * Per::$per.stride(&dims)],)*
                }
            }

            /// Makes this world equal to `other`, reusing its allocations.
            pub fn copy_from(&mut self, other: &World) {
                self.dims = other.dims;
                self.first_factory = other.first_factory;
                $(self.$field.clone_from(&other.$field);)*
            }

            /// A world of factory `f` alone, which steps as `f` would (the demonstrator
            /// looks ahead in such copies).
            pub fn one(&self, f: usize) -> World {
                let dims = Dims { factories: 1, ..self.dims };
                World {
                    dims,
                    first_factory: self.first_factory + f as u32,
                    $($field: {
                        let n = Per::$per.stride(&dims);
                        self.$field[f * n..(f + 1) * n].to_vec()
                    },)*
                }
            }

            /// Puts `one` (a world of one factory, as [`Self::one`] makes) back as factory `f`.
            pub fn put_one(&mut self, f: usize, one: &World) {
                debug_assert_eq!(one.dims, Dims { factories: 1, ..self.dims });
                $({
                    let n = Per::$per.stride(&self.dims);
                    self.$field[f * n..(f + 1) * n].copy_from_slice(&one.$field);
                })*
            }

            /// The bytes of a field, all factories.
            pub fn bytes(&self, f: Field) -> &[u8] {
                match f {
                    $(Field::$variant => bytemuck::cast_slice(&self.$field)),*
                }
            }

            pub fn bytes_mut(&mut self, f: Field) -> &mut [u8] {
                match f {
                    $(Field::$variant => bytemuck::cast_slice_mut(&mut self.$field)),*
                }
            }

            /// Factory `f`, read-only.
            pub fn factory(&self, f: usize) -> FactoryRef<'_> {
                let d = self.dims;
                FactoryRef {
                    f: self.first_factory + f as u32,
                    $($field: {
                        let at = f * Per::$per.stride(&d);
                        one_factory!(ref $per, self.$field[at..], Per::$per.used(&d))
                    },)*
                }
            }

            fn all_factories(&mut self) -> Factories<'_> {
                let first = self.first_factory as usize;
                Factories { first, count: self.dims.factories, dims: self.dims, $($field: &mut self.$field,)* }
            }
        }

        impl<'a> Factories<'a> {
            /// The first `mid` factories and the rest.
            fn split_at(self, mid: usize) -> (Self, Self) {
                let d = self.dims;
                $(let $field = self.$field.split_at_mut(mid * Per::$per.stride(&d));)*
                (
                    Factories { first: self.first, count: mid, dims: d, $($field: $field.0,)* },
                    Factories { first: self.first + mid, count: self.count - mid, dims: d, $($field: $field.1,)* },
                )
            }

            /// The first factory of the run.
            fn into_first(self) -> FactoryMut<'a> {
                let d = self.dims;
                FactoryMut { f: self.first as u32, $($field: one_factory!($per, self.$field, Per::$per.used(&d)),)* }
            }
        }
    };
    (@init $ty:ty) => { <$ty as Default>::default() };
    (@init $ty:ty, $init:expr) => { $init };
}

state! {
    Pos pos: Vec2i, per Lifter;
    Vel vel: Vec2i, per Lifter;
    /// The brick a lifter carries, `NONE` when empty.
    Cargo cargo: i32, per Lifter, init NONE;
    Health health: Health, per Lifter;
    /// scratch: where each lifter tries to go.
    Proposal proposal: Vec2i, per Lifter;
    /// scratch: `HIT_*` mask of why the proposal was rejected (0: accepted).
    Blocked blocked: u32, per Lifter;
    /// scratch: the brick each lifter would pick.
    Candidate candidate: i32, per Lifter, init NONE;
    Events events: StepEvents, per Lifter;
    /// The `HIT_*` mask of what blocked the lifter's last step: the contacts it is in, so
    /// that a contact's penalty is charged once (`Params::per_contact`). A reset clears it.
    Contact contact: u32, per Lifter;
    Totals totals: EventTotals, per Lifter;
    /// The reward of the last step.
    Reward reward: f32, per Lifter;
    /// The rewards of the steps since the last decision, summed: what the policy gets.
    DecisionReward decision_reward: f32, per Lifter;
    /// `slots` entries per lifter, nearest first, `NONE` when empty.
    Neighbours neighbours: i32, per NeighbourSlot, init NONE;
    Cells cells: CellStats, per Lifter;
    HumanPos human_pos: Vec2i, per Human;
    Walk walk: Walk, per Human;
    Shuttle shuttle: Shuttle, per Machine;
    /// Lay a brick on the floor with `FactoryMut::lay_brick`, which keeps `brick_bounds`.
    Bricks bricks: Brick, per Brick;
    /// A byte a brick, `BRICK_GROUP` to a word (`rules::assign_owners::owner_of`).
    Owner owner: u32, per BrickGroup, init NO_OWNERS;
    /// Where each group of bricks may lie on the floor (`BrickBounds`).
    BrickBounds brick_bounds: BrickBounds, per BrickGroup, init BrickBounds::EMPTY;
    Clock clock: Clock, per Factory;
    Stats stats: FactoryStats, per Factory;
    /// scratch: what `advance_clock` asks of `reset_factories`.
    Requests requests: ResetRequest, per Factory;
    /// `obs` floats per lifter.
    Obs obs: f32, per ObsFloat;
    /// Bit `a` set: discrete move `a` held for the next decision would run into
    /// something (`mask_moves`).
    UnsafeMoves unsafe_moves: u32, per Lifter;
    /// `action_words` per lifter: the actions the last step acted on.
    Actions actions: u32, per ActionWord;
}

impl FactoryMut<'_> {
    /// Puts brick `b` on the floor at `at` and grows its group's bounds to hold it: the
    /// one way to lay a brick outside a collection's layout, so that `brick_bounds` keeps
    /// holding every floor brick (rules that scan bricks skip a group by its bounds).
    pub fn lay_brick(&mut self, b: usize, at: Vec2i) {
        self.bricks[b] = Brick { x: at.x, y: at.y, holder: crate::sim::consts::BRICK_ON_FLOOR };
        self.brick_bounds[b / BRICK_GROUP as usize].extend(at.x, at.y);
    }
}

impl World {
    /// Runs `body` on every factory, in parallel (rayon, allocation-free).
    pub fn par_for_each_factory(&mut self, body: impl Fn(FactoryMut<'_>) + Sync + Send) {
        // A few runs per thread balance the load; below that, factories go one by one.
        let grain = (self.dims.factories / (4 * rayon::current_num_threads())).max(1);
        fn run(part: Factories<'_>, grain: usize, body: &(impl Fn(FactoryMut<'_>) + Sync + Send)) {
            if part.count > grain {
                let half = part.count / 2;
                let (a, b) = part.split_at(half);
                rayon::join(|| run(a, grain, body), || run(b, grain, body));
                return;
            }
            let mut rest = part;
            while rest.count > 0 {
                let (one, tail) = rest.split_at(1);
                body(one.into_first());
                rest = tail;
            }
        }
        run(self.all_factories(), grain, &body);
    }

    /// Runs `body` on factory `f` of this world alone (tests and tools).
    pub fn with_factory<R>(&mut self, f: usize, body: impl FnOnce(FactoryMut<'_>) -> R) -> R {
        let (_, from_f) = self.all_factories().split_at(f);
        body(from_f.into_first())
    }

    /// Refuses a world that `s` could not have made, naming the first fault: sizes that
    /// are not the scenario's, or a state that no run of the rules reaches, on which the
    /// CPU's rules would index out of range and the GPU's fused kernels could race
    /// (`rules::Access::Own` rests on a loaded lifter's cargo being a brick that it
    /// holds). Checked: each field's length; a lifter's cargo and its brick's holder name
    /// each other; every floor brick lies in its group's bounds (rules skip groups by
    /// them); a collection's delivered count is below its size and at most its delivered
    /// bricks (a collection is replaced only when every brick is delivered, so no lifter
    /// carries a brick of the one before); every human walks towards a waypoint of its
    /// route. Each holds between any two rules of a step, where the kernel tests start.
    /// Scratch fields and the observations are not checked: a step overwrites them
    /// before it reads them (a kernel test that starts mid-step fills them itself).
    pub fn check_consistent(&self, s: &Scenario) -> anyhow::Result<()> {
        let d = self.dims;
        anyhow::ensure!(d.factories >= 1, "the world has no factory");
        anyhow::ensure!(d == Dims::new(s, d.factories), "the world's sizes do not match the scenario's");
        for &f in Field::ALL {
            let (have, want) = (self.bytes(f).len(), f.bytes_per_factory(&d) * d.factories);
            anyhow::ensure!(
                have == want,
                "the world's `{}` holds {have} bytes, not the {want} its sizes call for",
                f.name()
            );
        }
        for f in 0..d.factories {
            let w = self.factory(f);
            for (i, &c) in w.cargo.iter().enumerate() {
                if c == NONE {
                    continue;
                }
                let holder = usize::try_from(c).ok().and_then(|b| w.bricks.get(b)).map(|b| b.holder);
                anyhow::ensure!(
                    holder == Some(i as i32),
                    "inconsistent world: factory {f}, lifter {i} carries brick {c}, {}",
                    match holder {
                        None => format!("but a factory has bricks 0..{}", d.bricks),
                        Some(h) => format!("whose holder is {h}, not lifter {i}"),
                    }
                );
            }
            for (b, brick) in w.bricks.iter().enumerate() {
                match brick.holder {
                    BRICK_ON_FLOOR => {
                        let g = &w.brick_bounds[b / BRICK_GROUP as usize];
                        anyhow::ensure!(
                            (g.x0()..=g.x1()).contains(&brick.x) && (g.y0()..=g.y1()).contains(&brick.y),
                            "inconsistent world: factory {f}, brick {b} lies on the floor at ({}, {}), outside its \
                             group's bounds ({}, {})..=({}, {}) (lay bricks with `FactoryMut::lay_brick`)",
                            brick.x,
                            brick.y,
                            g.x0(),
                            g.y0(),
                            g.x1(),
                            g.y1()
                        );
                    }
                    BRICK_DELIVERED => {}
                    h => {
                        let cargo = usize::try_from(h).ok().and_then(|i| w.cargo.get(i));
                        anyhow::ensure!(
                            cargo == Some(&(b as i32)),
                            "inconsistent world: factory {f}, brick {b} has holder {h}, {}",
                            match cargo {
                                None => format!(
                                    "which is neither a lifter (0..{}) nor -1 (floor) or -2 (delivered)",
                                    d.lifters
                                ),
                                Some(c) => format!("but lifter {h} carries {c}"),
                            }
                        );
                    }
                }
            }
            let delivered = w.bricks.iter().filter(|b| b.holder == BRICK_DELIVERED).count();
            let counted = w.clock.collection_delivered as usize;
            // Restocked on delivery, delivered bricks are back on the floor.
            let restocked = s.params.restock_on_delivery != 0;
            anyhow::ensure!(
                counted < d.bricks && (counted <= delivered || restocked),
                "inconsistent world: factory {f} counts {counted} bricks of its collection of {} delivered, and {delivered} \
                 are",
                d.bricks
            );
            for (h, walk) in w.walk.iter().enumerate() {
                let stops = s.routes[h].count;
                anyhow::ensure!(
                    walk.target < stops,
                    "inconsistent world: factory {f}, human {h} walks to waypoint {} of a route of {stops} waypoints",
                    walk.target
                );
            }
        }
        Ok(())
    }
}
