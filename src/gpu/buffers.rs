//! Every buffer a kernel can bind: the two uniforms, one per scenario array
//! ([`SceneArray`]) and one per state field ([`Field`]), all from the simulator's tables.
//! The binding number is fixed per buffer, the same in every kernel, and the WGSL global
//! has the scenario's or the [`crate::sim::state::World`]'s field name. Kernels read a
//! scenario array through its generated accessor (`boxes_at(i)`), whether the array is
//! bound as storage or, packed into words, as a uniform buffer
//! ([`scene_in_uniform`]).

use super::prelude::{element, scalar};
use crate::sim::layout::{ChunkInfo, Params, Scalar, Shape, structs};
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

    /// The name of the data: the WGSL global's, but for a scenario array in a uniform
    /// buffer ([`Self::wgsl_name`]).
    pub fn name(self) -> &'static str {
        match self {
            Buf::Params => "params",
            Buf::Chunk => "chunk",
            Buf::Scene(a) => a.name(),
            Buf::State(f) => f.name(),
        }
    }

    /// The WGSL global's name: a scenario array in a uniform buffer is `<name>_words`, so
    /// that only its accessor reads it.
    pub fn wgsl_name(self, uniform_scene: u32) -> String {
        match self {
            Buf::Scene(a) if scene_in_uniform(uniform_scene, a) => format!("{}_words", a.name()),
            b => b.name().to_string(),
        }
    }

    /// The WGSL type of the binding: the struct of a uniform, an array otherwise; a
    /// scenario array in a uniform buffer is its words, four to an element, as uniform
    /// arrays need a stride of 16 bytes.
    pub fn wgsl_type(self, uniform_scene: u32) -> String {
        match self {
            Buf::Params => "Params".into(),
            Buf::Chunk => "ChunkInfo".into(),
            Buf::Scene(a) if scene_in_uniform(uniform_scene, a) => {
                format!("array<vec4<u32>, {}>", UNIFORM_SCENE_BYTES / 16)
            }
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

    /// With `uniform_scene` the scenario arrays in uniform buffers ([`scene_in_uniform`]).
    pub fn is_uniform(self, uniform_scene: u32) -> bool {
        match self {
            Buf::Params | Buf::Chunk => true,
            Buf::Scene(a) => scene_in_uniform(uniform_scene, a),
            Buf::State(_) => false,
        }
    }
}

/// Whether bit `a` of `uniform_scene` (`ArraySizes::uniform_scene`) is set: scenario array
/// `a` is bound as a uniform buffer of its words, not as storage.
pub fn scene_in_uniform(uniform_scene: u32, a: SceneArray) -> bool {
    uniform_scene & (1 << a as u32) != 0
}

/// Bytes of a scenario array's uniform buffer: the least `maxUniformBufferBindingSize`
/// WebGPU allows, so that its WGSL array has one size on every device that takes it. An
/// array longer than this stays in storage.
pub const UNIFORM_SCENE_BYTES: u64 = 65_536;

/// `fn <name>_at(i: u32) -> <element>`: element `i` of scenario array `a`, the one way
/// kernels read it. In storage it is an index; in a uniform buffer ([`Buf::wgsl_type`])
/// each 32-bit field is its word of the packed array, bitcast to the field's type.
pub fn scene_accessor(a: SceneArray, uniform: bool) -> String {
    let name = a.name();
    let ty = element(a.shape());
    if !uniform {
        return format!("fn {name}_at(i: u32) -> {ty} {{\n    return {name}[i];\n}}\n");
    }
    let word = |k: String, s: Scalar| {
        let w = format!("{name}_words[({k}) / 4u][({k}) % 4u]");
        match s {
            Scalar::U32 => w,
            other => format!("bitcast<{}>({w})", scalar(other)),
        }
    };
    let value = match a.shape() {
        Shape::Scalar(s) => word("i".into(), s),
        Shape::Vec4(s) => format!("bitcast<vec4<{}>>({name}_words[i])", scalar(s)),
        Shape::Struct(st) => {
            let layout = structs().into_iter().find(|l| l.name == st).expect("a shared struct");
            let fields: Vec<String> =
                layout.fields.iter().map(|&(_, s, offset)| word(format!("w + {}u", offset / 4), s)).collect();
            return format!(
                "fn {name}_at(i: u32) -> {ty} {{\n    let w = i * {}u;\n    return {ty}({});\n}}\n",
                layout.size / 4,
                fields.join(", ")
            );
        }
    };
    format!("fn {name}_at(i: u32) -> {ty} {{\n    return {value};\n}}\n")
}
