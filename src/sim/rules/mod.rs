//! The rules of the factory (docs/architecture.md#the-step), one per concern, in step order.
//!
//! Rule `X` is the function `X` in `src/sim/rules/X.rs`, the CPU twin of the WGSL kernel
//! `shaders/X.wgsl`, and is checked against it by `cargo test --test kernels X`. The one
//! list of names is `with_rules!`: it declares the rule modules and [`RULES`] here, the
//! kernels of the GPU path (`gpu::kernels`, which includes `shaders/X.wgsl` for each) and
//! one kernel test per rule, so a rule without a shader, or a shader without a rule, does
//! not compile.
//!
//! A rule works on one factory: a rule with a thread per factory ([`Threads::Factory`])
//! reads and writes that factory's entries alone. Within a rule every entity reads only
//! the state that the earlier rules wrote and writes only its own entries, so a GPU thread per entity
//! ([`Threads`]) computes the same thing as the CPU's loop, in any order. Each rule also
//! declares what it reads and writes ([`Spec::bindings`]): the GPU path binds exactly
//! that, and the kernel tests fill what a rule fully overwrites with a sentinel.

use crate::sim::rng::RngKey;
use crate::sim::scenario::{Scenario, SceneArray};
use crate::sim::state::{FactoryMut, Field};

/// The rules in step order. Invoking `with_rules!(m)` expands to `m! { advance_machines,
/// advance_humans, … }`, so every list of rules is made from this one.
#[macro_export]
macro_rules! with_rules {
    ($m:ident) => {
        $m! {
            advance_machines,
            advance_humans,
            propose_moves,
            resolve_moves,
            commit_moves,
            choose_picks,
            resolve_picks,
            drop_bricks,
            apply_faults,
            advance_clock,
            reset_factories,
            assign_owners,
            assign_partitions,
            observe,
            cast_rays,
            mask_moves
        }
    };
}

macro_rules! declare_rules {
    ($($name:ident),*) => {
        $(pub mod $name;)*
        /// Every rule, in step order.
        pub const RULES: &[Rule] = &[$(Rule { name: stringify!($name), run: $name::$name, spec: $name::SPEC }),*];
    };
}

with_rules!(declare_rules);

/// How a rule uses a piece of data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Read,
    /// Every entry (or, for `obs`, every element of the rule's part) is written whatever it
    /// held before: kernel tests pre-fill these with a sentinel.
    Write,
    /// Read and written, some entries possibly left as they were; a thread may use
    /// entries of other entities (a thread per factory: any of its factory's).
    Modify,
    /// Read and written, each thread only at its own entity's entries of the field: for
    /// every field but `bricks` the entity's own; for a lifter's `bricks`, the brick its
    /// cargo names (whose holder is that lifter, never a floor brick) or the floor brick
    /// it wins (only the lowest-index lifter choosing a brick wins it). No two threads'
    /// entries meet within a step, so two rules of one thread kind that both `Own` a
    /// field may run in one thread, one after the other (`resolve_picks` and
    /// `drop_bricks`). Other rules may still read those entries: `Read`, `Write` or
    /// `Modify` beside `Own` keeps two rules apart. A rule marking `bricks` `Own` must mean
    /// exactly those bricks, or the plan fuses it wrongly.
    Own,
}

/// What one thread of a rule's kernel stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threads {
    Factory,
    Lifter,
    Human,
    Machine,
    /// A group of `BRICK_GROUP` consecutive bricks.
    BrickGroup,
}

impl Threads {
    /// Threads per factory.
    pub fn per_factory(self, s: &Scenario) -> u32 {
        let p = &s.params;
        match self {
            Threads::Factory => 1,
            Threads::Lifter => p.lifters,
            Threads::Human => p.humans,
            Threads::Machine => p.machines,
            Threads::BrickGroup => p.bricks.div_ceil(crate::sim::consts::BRICK_GROUP),
        }
    }
}

/// When a rule runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Every step: the factory's dynamics.
    Dynamics,
    /// After the dynamics, and after a reset: what the policy observes.
    Observation,
}

/// A piece of data a rule uses: an array of the scenario or a field of the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Data {
    Scene(SceneArray),
    State(Field),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    pub data: Data,
    pub access: Access,
}

impl Field {
    pub const fn read(self) -> Binding {
        Binding { data: Data::State(self), access: Access::Read }
    }
    pub const fn write(self) -> Binding {
        Binding { data: Data::State(self), access: Access::Write }
    }
    pub const fn modify(self) -> Binding {
        Binding { data: Data::State(self), access: Access::Modify }
    }
    pub const fn own(self) -> Binding {
        Binding { data: Data::State(self), access: Access::Own }
    }
}

impl SceneArray {
    pub const fn read(self) -> Binding {
        Binding { data: Data::Scene(self), access: Access::Read }
    }
}

/// What a rule's file declares beside its function.
#[derive(Clone, Copy, Debug)]
pub struct Spec {
    pub threads: Threads,
    pub phase: Phase,
    /// Besides the scenario's parameters, which every rule reads.
    pub bindings: &'static [Binding],
}

/// One rule: its name (file, function, shader, kernel test), its CPU function and spec.
#[derive(Clone, Copy, Debug)]
pub struct Rule {
    pub name: &'static str,
    pub run: fn(&Scenario, &mut FactoryMut<'_>),
    pub spec: Spec,
}

/// The rule called `name`.
pub fn rule(name: &str) -> Option<&'static Rule> {
    RULES.iter().find(|r| r.name == name)
}

/// The rules of a phase, in step order.
pub fn phase(phase: Phase) -> impl Iterator<Item = &'static Rule> {
    RULES.iter().filter(move |r| r.spec.phase == phase)
}

/// One decision of one factory: `decision_period` steps with the actions held, then
/// the observations.
pub fn step_factory(s: &Scenario, w: &mut FactoryMut) {
    for _ in 0..s.params.decision_period {
        dynamics_step(s, w);
    }
    observe_factory(s, w);
}

/// One step of the factory's dynamics (0.1 s), observations aside.
pub fn dynamics_step(s: &Scenario, w: &mut FactoryMut) {
    for rule in phase(Phase::Dynamics) {
        (rule.run)(s, w);
    }
}

/// What the policy observes, from the state.
pub fn observe_factory(s: &Scenario, w: &mut FactoryMut) {
    for rule in phase(Phase::Observation) {
        (rule.run)(s, w);
    }
}

/// A factory's first state: `reset_factories` as asked by `w.requests` (a fresh episode
/// and collection), then the observations.
pub fn start_factory(s: &Scenario, w: &mut FactoryMut) {
    reset_factories::reset_factories(s, w);
    observe_factory(s, w);
}

/// The counter-RNG key of a draw in factory `w` at its current episode and step.
fn key(s: &Scenario, w: &FactoryMut, stream: u32, item: u32) -> RngKey {
    RngKey { seed: s.params.seed, factory: w.f, episode: w.clock.episode, step: w.clock.step, stream, item }
}
