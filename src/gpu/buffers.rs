//! Every buffer a kernel can bind: the two uniforms, one per scenario array
//! ([`SceneArray`]) and one per state field ([`Field`]), all from the simulator's tables.
//! The binding number is fixed per buffer, the same in every kernel, and the WGSL global
//! has the scenario's or the [`crate::sim::state::World`]'s field name.

use super::prelude::element;
use crate::sim::layout::{ChunkInfo, Params};
use crate::sim::rules::Data;
use crate::sim::scenario::SceneArray;
use crate::sim::state::Field;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Buf {
    /// The scenario's single numbers (uniform).
    Params,
    /// Which factories a dispatch covers (uniform, one per chunk).
    Chunk,
    /// Read-only, shared by every chunk.
    Scene(SceneArray),
    /// Per-factory state, one buffer per chunk of factories.
    State(Field),
}

impl From<Data> for Buf {
    fn from(d: Data) -> Self {
        match d {
            Data::Scene(a) => Buf::Scene(a),
            Data::State(f) => Buf::State(f),
        }
    }
}

impl Buf {
    pub fn binding(self) -> u32 {
        let scene = SceneArray::ALL.len() as u32;
        match self {
            Buf::Params => 0,
            Buf::Chunk => 1,
            Buf::Scene(a) => 2 + a as u32,
            Buf::State(f) => 2 + scene + f as u32,
        }
    }

    /// The WGSL global's name.
    pub fn name(self) -> &'static str {
        match self {
            Buf::Params => "params",
            Buf::Chunk => "chunk",
            Buf::Scene(a) => a.name(),
            Buf::State(f) => f.name(),
        }
    }

    /// The WGSL type of the binding: the struct of a uniform, an array otherwise.
    pub fn wgsl_type(self) -> String {
        match self {
            Buf::Params => "Params".into(),
            Buf::Chunk => "ChunkInfo".into(),
            Buf::Scene(a) => format!("array<{}>", element(a.shape())),
            Buf::State(f) => format!("array<{}>", element(f.shape())),
        }
    }

    /// Bytes of one element.
    pub fn element_bytes(self) -> usize {
        match self {
            Buf::Params => size_of::<Params>(),
            Buf::Chunk => size_of::<ChunkInfo>(),
            Buf::Scene(a) => a.element_bytes(),
            Buf::State(f) => f.element_bytes(),
        }
    }

    pub fn is_uniform(self) -> bool {
        matches!(self, Buf::Params | Buf::Chunk)
    }
}
