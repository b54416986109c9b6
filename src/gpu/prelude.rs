//! The generated part of every shader: the constants of `sim::consts`, the shared structs
//! of `sim::layout` and the per-factory strides of `sim::state`, written as WGSL from
//! their one Rust definition.

use crate::sim::consts::{ALL, Value};
use crate::sim::layout::{Scalar, Shape, structs};
use crate::sim::state::{Field, Per};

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

pub fn scalar(s: Scalar) -> &'static str {
    match s {
        Scalar::I32 => "i32",
        Scalar::U32 => "u32",
        Scalar::F32 => "f32",
    }
}

/// The WGSL type of an array element.
pub fn element(shape: Shape) -> String {
    match shape {
        Shape::Scalar(s) => scalar(s).to_string(),
        Shape::Vec4(s) => format!("vec4<{}>", scalar(s)),
        Shape::Struct(name) => name.to_string(),
    }
}

/// `fn stride_<per>() -> u32`: elements per factory of a state field, the
/// [`Per::stride`] of the CPU path as a WGSL expression over `params`.
fn stride_function(per: Per) -> String {
    let (name, used) = match per {
        Per::Lifter => ("lifter", "params.lifters"),
        Per::NeighbourSlot => ("neighbour_slot", "params.lifters * params.neighbour_slots"),
        Per::Human => ("human", "params.humans"),
        Per::Machine => ("machine", "params.machines"),
        Per::Brick => ("brick", "params.bricks"),
        Per::BrickGroup => ("brick_group", "(params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP"),
        Per::Factory => ("factory", "1u"),
        Per::ObsFloat => ("obs_float", "params.lifters * params.obs_len"),
        Per::ActionWord => ("action_word", "params.lifters * select(1u, 2u, params.continuous != 0u)"),
    };
    format!("fn stride_{name}() -> u32 {{\n    return max({used}, 1u);\n}}\n")
}

/// Every shared struct's WGSL declaration.
pub fn wgsl_structs() -> String {
    structs()
        .iter()
        .map(|s| {
            let body: String =
                s.fields.iter().map(|(n, t, _)| format!("    {}: {},\n", wgsl_ident(n), scalar(*t))).collect();
            format!("struct {} {{\n{body}}}\n", s.name)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Constants and structs, as every kernel's source begins.
pub fn wgsl_prelude() -> String {
    let consts: String = ALL
        .iter()
        .map(|(name, v)| match v {
            Value::U32(x) => format!("const {name}: u32 = {x}u;\n"),
            Value::I32(x) => format!("const {name}: i32 = {x}i;\n"),
            Value::F32(x) => format!("const {name}: f32 = {x:e}f;\n"),
        })
        .collect();
    format!("// Generated from src/sim/consts.rs and src/sim/layout.rs. Do not edit.\n{consts}\n{}", wgsl_structs())
}

/// `fn stride_<per>()` for every kind of count the state uses (from src/sim/state.rs);
/// they read `params`, so they follow a kernel's bindings.
pub fn wgsl_strides() -> String {
    let mut pers: Vec<Per> = vec![];
    for f in Field::ALL {
        if !pers.contains(&f.per()) {
            pers.push(f.per());
        }
    }
    pers.into_iter().map(stride_function).collect::<Vec<_>>().join("\n")
}
