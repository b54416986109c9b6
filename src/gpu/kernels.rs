//! The WGSL kernels, one per rule of [`crate::sim::rules`]: which buffers each binds and
//! how many threads it runs per factory come from the rule's spec, and its shader is
//! composed from the generated prelude, the shared helpers and its own file in
//! `shaders/`, named like the rule.
//!
//! Kernel `<name>` lives in `shaders/<name>.wgsl`, which holds only the rule, for one
//! thread:
//!
//! - `fn <name>_at(f: u32, i: u32, id: u32)` for a kernel with a thread per entity: `f` is
//!   the factory within the chunk, `i` the entity within the factory (lifter, human,
//!   machine or brick, as [`Threads`] says; the shader may name it `h`, `m`, `j`…),
//!   and `id = f * n + i` the thread's index in the chunk, which also indexes the
//!   per-entity buffers;
//! - `fn <name>_at(f: u32)` for a kernel with a thread per factory ([`Threads::Factory`]).
//!
//! [`Kernel::compose`] generates the entry point, `@compute fn <name>`: it computes the
//! thread's index, returns when it lies beyond the chunk's `factories * n` threads (`n`
//! from the kernel's [`Threads`]) and calls the body. A shader therefore declares no
//! `@compute` entry of its own; composing one that does, or that lacks its body function,
//! fails with an error naming the kernel. Helpers in `shaders/lib/` other than
//! `common.wgsl` touch bindings, so a kernel includes one only when it calls it.
//!
//! A step dispatches [`Pass`]es: one kernel, or consecutive kernels that the same threads
//! may run one body after another ([`may_follow`], [`plan_passes`]), composed into one
//! module with one generated entry point that calls each body in turn.
//!
//! Observations are written through `put_obs(at, v)`, never by indexing `obs`, so that
//! the pass's layout decides how they reach memory: a store in place, or with
//! [`ArraySizes::staged_obs_rows`] a row of the workgroup's stage, which the entry point
//! stores after a barrier ([`Grid::ObsRows`]; its bounds check skips the bodies rather
//! than returning, so every thread reaches the barrier).
//!
//! A rule may have a second layout in `shaders/variants/<name>_<layout>.wgsl`, compiled
//! when an [`ArraySizes`] option asks for it and checked against the same CPU twin:
//! `cast_rays_per_ray.wgsl`, `fn cast_rays_at(f: u32, block: u32, lid: u32)` for a
//! workgroup per block of a factory's lifters and a thread per ray ([`Grid::RayBlocks`]).

use super::buffers::{Buf, scene_accessor, scene_in_uniform};
use super::prelude::{wgsl_prelude, wgsl_strides};
use crate::sim::consts::{MAX_LIFTERS, MAX_NEIGHBOUR_SLOTS, MAX_RAYS, obs_len};
use crate::sim::rules::{self, Access, Binding, Data, Threads};
use crate::sim::scenario::{Scenario, SceneArray};
use crate::sim::state::Field;

/// Threads per workgroup of every kernel (`WORKGROUP` in the shaders).
pub const WORKGROUP: u32 = 64;

/// `shaders/lib/common.wgsl`, the helpers every kernel includes (public for helper tests).
pub const COMMON: &str = include_str!("../../shaders/lib/common.wgsl");

/// Helpers that use bindings: (function name, source). A kernel includes each it calls.
const HELPERS: &[(&str, &str)] = &[
    ("group_within", include_str!("../../shaders/lib/group_within.wgsl")),
    ("nearest_active", include_str!("../../shaders/lib/nearest_active.wgsl")),
    ("ray_box", include_str!("../../shaders/lib/rays.wgsl")),
    ("solid_rect", include_str!("../../shaders/lib/solid_rect.wgsl")),
];

/// Helpers whose loads a subgroup's lanes share ([`ArraySizes::subgroup_loads`]): each
/// function, the file that shares them by subgroup shuffles (`shaders/lib/shared_loads/`,
/// which all call [`SHARE`]) and the one that loads in every lane instead
/// (`shaders/lib/plain_loads/`). A kernel that calls one needs every lane of a subgroup
/// running, so its pass gets the entry point of [`Kernel::shares_loads`].
const SHARED_LOADS: &[(&str, &str, &str)] = &[
    (
        "nearest_active_shared",
        include_str!("../../shaders/lib/shared_loads/nearest_active.wgsl"),
        include_str!("../../shaders/lib/plain_loads/nearest_active.wgsl"),
    ),
    (
        "lifter_newly_hit_shared",
        include_str!("../../shaders/lib/shared_loads/lifter_newly_hit.wgsl"),
        include_str!("../../shaders/lib/plain_loads/lifter_newly_hit.wgsl"),
    ),
    (
        "near_groups_shared",
        include_str!("../../shaders/lib/shared_loads/near_groups.wgsl"),
        include_str!("../../shaders/lib/plain_loads/near_groups.wgsl"),
    ),
    (
        "machine_newly_hit_shared",
        include_str!("../../shaders/lib/shared_loads/machine_newly_hit.wgsl"),
        include_str!("../../shaders/lib/plain_loads/machine_newly_hit.wgsl"),
    ),
];

/// Which lanes load and hold what: the part of the shared loads every function uses (public
/// for the kernel test that checks it on its own, subgroups full and not).
pub const SHARE: (&str, &str) = ("share", include_str!("../../shaders/lib/shared_loads/share.wgsl"));

/// Whether `c` may continue a WGSL identifier.
fn identifier_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Where `token` (a name and what follows it, such as `obs[`) starts in WGSL `source` as a
/// whole name: not the tail of a longer one (`xobs[`).
fn whole_name_at<'a>(source: &'a str, token: &'a str) -> impl Iterator<Item = usize> + 'a {
    source.match_indices(token).map(|(at, _)| at).filter(|&at| !source[..at].ends_with(identifier_char))
}

/// Whether WGSL `source` calls `function` (not only defines it).
fn calls(source: &str, function: &str) -> bool {
    whole_name_at(source, &format!("{function}(")).any(|at| !source[..at].trim_end().ends_with("fn"))
}

/// Another layout of a rule's kernel, with its own shader in `shaders/variants/`.
struct Variant {
    rule: &'static str,
    /// Within `shaders/`.
    file: &'static str,
    source: &'static str,
}

/// `cast_rays` laid out with a thread per (lifter, ray) ([`ArraySizes::ray_threads`]).
const PER_RAY: Variant = Variant {
    rule: "cast_rays",
    file: "variants/cast_rays_per_ray.wgsl",
    source: include_str!("../../shaders/variants/cast_rays_per_ray.wgsl"),
};

/// Threads per workgroup of the per-ray `cast_rays` at most: what wgpu's default limits
/// (`max_compute_invocations_per_workgroup`) let every adapter run.
pub const MAX_RAY_BLOCK_THREADS: u32 = 256;

/// How a kernel's threads sit in workgroups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grid {
    /// [`WORKGROUP`] threads per workgroup, one per entity of the kernel's [`Threads`], the
    /// factories' threads one after another.
    Entities,
    /// The per-ray `cast_rays`'s workgroups.
    RayBlocks(RayBlocks),
    /// As [`Grid::Entities`] with this many threads per workgroup (at most [`WORKGROUP`]):
    /// a pass whose observations are staged in workgroup memory
    /// ([`ArraySizes::staged_obs_rows`]), a thread's row each.
    ObsRows(u32),
}

/// `blocks` workgroups per factory, each of `threads` threads: `lifters` of the factory's
/// lifters, a thread per ray (`threads` rounded up to whole warps of 32).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RayBlocks {
    pub lifters: u32,
    pub threads: u32,
    pub blocks: u32,
}

impl Grid {
    /// Workgroups for `factories` factories of a kernel with `per_factory` threads each.
    pub fn workgroups(self, per_factory: u32, factories: usize) -> u64 {
        match self {
            Grid::Entities => (per_factory as u64 * factories as u64).div_ceil(WORKGROUP as u64),
            Grid::RayBlocks(b) => b.blocks as u64 * factories as u64,
            Grid::ObsRows(rows) => (per_factory as u64 * factories as u64).div_ceil(rows as u64),
        }
    }
}

/// The sizes a kernel's private arrays are declared with: the scenario's own (the
/// pipelines are compiled per scenario), so that a lifter's thread does not carry, and
/// zero-fill on entry as naga's output does, arrays sized for the largest scenario
/// (64 lifters, 64 rays): 2.9 KB per lifter thread in `assign_partitions` and
/// `cast_rays` before. The loops run to `params`' counts, which equal these, unless
/// `constant_counts` compiles them to the constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ArraySizes {
    pub lifters: u32,
    /// May be 0; the arrays still have one element, as a zero-length array is not WGSL.
    pub rays: u32,
    pub neighbour_slots: u32,
    /// Loops over lifters, rays and neighbour slots (and the entry point's division by
    /// the lifters) run to the counts above as constants, not to `params`' ones, so that
    /// a driver may unroll them and divide by a constant ([`GpuOptions::constant_counts`](super::GpuOptions::constant_counts)).
    pub constant_counts: bool,
    /// `cast_rays` runs a thread per (lifter, ray), in workgroups of a factory's lifters
    /// ([`Grid::RayBlocks`], [`GpuOptions::ray_threads`](super::GpuOptions::ray_threads)).
    pub ray_threads: bool,
    /// Timing only: `put_obs` adds each observation element to a per-thread sum instead
    /// of storing it, and the thread stores the sum once, at its own index of `obs`
    /// ([`GpuOptions::skip_obs_stores`](super::GpuOptions::skip_obs_stores)).
    pub skip_obs_stores: bool,
    /// Observations staged in workgroup memory: a pass that writes them runs this many
    /// lifters a workgroup ([`Grid::ObsRows`]), `put_obs` writes into the workgroup's
    /// rows, and after a barrier the workgroup stores them together, consecutive threads
    /// consecutive words, instead of each thread its own row 4 × `obs_len` bytes from the
    /// next one's ([`GpuOptions::stage_obs_stores`](super::GpuOptions::stage_obs_stores)).
    /// 0: each thread stores its own.
    pub staged_obs_rows: u32,
    /// Loops over a factory's objects that call a [`SHARED_LOADS`] helper load each
    /// object once per subgroup and pass it between lanes by `subgroupShuffle`
    /// (`shaders/lib/shared_loads/`), rather than in every lane: on a device with
    /// `SUBGROUP`, unless [`GpuOptions::plain_loads`](super::GpuOptions::plain_loads).
    pub subgroup_loads: bool,
    /// Bit `a` set: scenario array `a` ([`SceneArray`] as `u32`) is bound as a uniform
    /// buffer of its words ([`super::buffers::scene_accessor`]), not as storage. On
    /// lavapipe a word from a uniform buffer costs about a sixth of one from storage
    /// (docs/gpu.md, "The scene in uniform buffers"); [`GpuOptions::scene_in_storage`](super::GpuOptions::scene_in_storage) keeps them all in storage.
    pub uniform_scene: u32,
}

/// The `params` fields [`ArraySizes::constant_counts`] replaces, and their constants.
const COUNTED: [(&str, &str); 3] = [
    ("params.lifters", "COUNT_LIFTERS"),
    ("params.rays", "COUNT_RAYS"),
    ("params.neighbour_slots", "COUNT_NEIGHBOUR_SLOTS"),
];

impl ArraySizes {
    /// The largest every scenario may have (`sim::consts`).
    pub const MAX: ArraySizes = ArraySizes {
        lifters: MAX_LIFTERS,
        rays: MAX_RAYS,
        neighbour_slots: MAX_NEIGHBOUR_SLOTS,
        constant_counts: false,
        ray_threads: false,
        skip_obs_stores: false,
        staged_obs_rows: 0,
        subgroup_loads: false,
        uniform_scene: 0,
    };

    pub fn of(s: &Scenario) -> ArraySizes {
        ArraySizes {
            lifters: s.params.lifters,
            rays: s.params.rays,
            neighbour_slots: s.params.neighbour_slots,
            constant_counts: false,
            ray_threads: false,
            skip_obs_stores: false,
            staged_obs_rows: 0,
            subgroup_loads: false,
            uniform_scene: 0,
        }
    }

    /// Whether scenario array `a` is bound as a uniform buffer ([`Self::uniform_scene`]).
    pub fn uniform_scene(&self, a: SceneArray) -> bool {
        scene_in_uniform(self.uniform_scene, a)
    }

    /// Floats of one lifter's observation, as the scenario's `params.obs_len`.
    pub fn obs_len(&self) -> u32 {
        obs_len(self.neighbour_slots, self.rays)
    }

    /// The workgroups of the per-ray `cast_rays`: as many whole lifters as
    /// [`MAX_RAY_BLOCK_THREADS`] holds (at least one, as a lifter has at most
    /// `MAX_RAYS` ≤ 256 rays), their rays rounded up to warps of 32 threads.
    pub fn ray_blocks(&self) -> RayBlocks {
        let rays = self.rays.max(1);
        let lifters = (MAX_RAY_BLOCK_THREADS / rays).clamp(1, self.lifters.max(1));
        let threads = (lifters * rays).next_multiple_of(32).min(MAX_RAY_BLOCK_THREADS);
        RayBlocks { lifters, threads, blocks: self.lifters.div_ceil(lifters) }
    }

    fn wgsl(&self) -> String {
        let RayBlocks { lifters, threads, blocks } = self.ray_blocks();
        format!(
            "\n// Array sizes and counts of this scenario (src/gpu/kernels.rs ArraySizes).\n\
             const SCENE_LIFTERS: u32 = {}u;\nconst SCENE_RAYS: u32 = {}u;\n\
             const SCENE_NEIGHBOUR_SLOTS: u32 = {}u;\n\
             // A cell is the floor's rectangle cut by at most one bisector per other lifter.\n\
             const SCENE_CELL_VERTICES: u32 = {}u;\n\
             const COUNT_LIFTERS: u32 = {}u;\nconst COUNT_RAYS: u32 = {}u;\nconst COUNT_NEIGHBOUR_SLOTS: u32 = {}u;\n\
             // The workgroups of cast_rays with a thread per ray (Grid::RayBlocks).\n\
             const RAY_BLOCK_LIFTERS: u32 = {lifters}u;\nconst RAY_BLOCK_THREADS: u32 = {threads}u;\n\
             const RAY_BLOCKS: u32 = {blocks}u;\n",
            self.lifters,
            self.rays.max(1),
            self.neighbour_slots.max(1),
            4 + self.lifters,
            self.lifters,
            self.rays,
            self.neighbour_slots,
        )
    }

    /// `put_obs`, through which every kernel writes `obs`: a store; with
    /// [`Self::skip_obs_stores`] an add to the thread's `obs_sum`, which the entry point
    /// stores at the end, so that the compiler keeps all the work the observations need;
    /// with [`Self::staged_obs_rows`] a write into the workgroup's stage, which the entry
    /// point stores after its barrier.
    fn put_obs(&self) -> String {
        if self.skip_obs_stores {
            "// put_obs (src/gpu/kernels.rs ArraySizes::skip_obs_stores): timing only, the sum of the\n\
             // observations is stored once per thread instead of each one.\n\
             var<private> obs_sum: f32;\n\
             fn put_obs(at: u32, v: f32) {\n    obs_sum += v;\n}\n"
                .to_string()
        } else if self.staged_obs_rows > 0 {
            format!(
                "// put_obs (src/gpu/kernels.rs ArraySizes::staged_obs_rows): element `at` of this chunk's\n\
                 // observations, into the workgroup's rows, which the entry point stores together.\n\
                 const STAGED_OBS_LEN: u32 = {}u;\n\
                 var<workgroup> obs_stage: array<f32, {}>;\n\
                 // Where the workgroup's first row begins in `obs`.\n\
                 var<private> obs_stage_start: u32;\n\
                 fn put_obs(at: u32, v: f32) {{\n    obs_stage[at - obs_stage_start] = v;\n}}\n",
                self.obs_len(),
                self.staged_obs_rows * self.obs_len()
            )
        } else {
            "// put_obs (src/gpu/kernels.rs ArraySizes::put_obs): element `at` of this chunk's observations.\n\
             fn put_obs(at: u32, v: f32) {\n    obs[at] = v;\n}\n"
                .to_string()
        }
    }

    /// `wgsl` with each counted `params` field (a whole name, not a prefix of a longer
    /// one) replaced by its constant, when [`Self::constant_counts`] asks for it.
    fn counted(&self, wgsl: &str) -> String {
        if !self.constant_counts {
            return wgsl.to_string();
        }
        let mut out = wgsl.to_string();
        for (field, constant) in COUNTED {
            let mut replaced = String::with_capacity(out.len());
            let mut rest = out.as_str();
            while let Some(at) = rest.find(field) {
                let after = &rest[at + field.len()..];
                let whole = !after.starts_with(identifier_char);
                replaced.push_str(&rest[..at]);
                replaced.push_str(if whole { constant } else { field });
                rest = after;
            }
            replaced.push_str(rest);
            out = replaced;
        }
        out
    }
}

/// One compute kernel: a rule and its shader.
pub struct Kernel {
    pub name: &'static str,
    source: &'static str,
    pub threads: Threads,
    /// Besides `params` and `chunk`, which every kernel binds.
    pub bindings: &'static [Binding],
}

macro_rules! kernel_list {
    ($($name:ident),*) => {
        /// Every kernel, in step order. Each includes its rule's shader, so a rule without
        /// its file does not compile.
        pub const KERNELS: &[Kernel] = &[$(Kernel {
            name: stringify!($name),
            source: include_str!(concat!("../../shaders/", stringify!($name), ".wgsl")),
            threads: rules::$name::SPEC.threads,
            bindings: rules::$name::SPEC.bindings,
        }),*];
    };
}
crate::with_rules!(kernel_list);

/// Whether WGSL `source` indexes the `obs` binding (`obs[`, not `xobs[`).
fn indexes_obs(source: &str) -> bool {
    whole_name_at(source, "obs[").next().is_some()
}

/// The first scenario array that WGSL `source` indexes itself rather than through its
/// accessor.
fn indexes_scene(source: &str) -> Option<SceneArray> {
    SceneArray::ALL.iter().copied().find(|a| whole_name_at(source, &format!("{}[", a.name())).next().is_some())
}

pub fn kernel(name: &str) -> Option<&'static Kernel> {
    KERNELS.iter().find(|k| k.name == name)
}

/// [`Threads::per_factory`] as a WGSL expression over `params`, for the generated entry
/// point.
fn wgsl_count(t: Threads) -> &'static str {
    match t {
        Threads::Factory => "1u",
        Threads::Lifter => "params.lifters",
        Threads::Human => "params.humans",
        Threads::Machine => "params.machines",
        Threads::BrickGroup => "(params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP",
    }
}

/// What one thread stands for, in the generated entry point's comment.
fn what(t: Threads) -> &'static str {
    match t {
        Threads::Factory => "factory",
        Threads::Lifter => "(factory, lifter)",
        Threads::Human => "(factory, human)",
        Threads::Machine => "(factory, machine)",
        Threads::BrickGroup => "(factory, group of bricks)",
    }
}

impl Kernel {
    /// Every binding, `params` and `chunk` first.
    pub fn all_bindings(&self) -> Vec<(Buf, Access)> {
        Pass::single(self).all_bindings()
    }

    /// The complete WGSL source of this kernel alone ([`Pass::compose`]).
    pub fn compose(&self, sizes: &ArraySizes) -> anyhow::Result<String> {
        Pass::single(self).compose(sizes)
    }

    /// The shader this kernel is compiled from with `sizes`: its rule's file, or for
    /// `cast_rays` with [`ArraySizes::ray_threads`] the per-ray layout.
    fn source(&self, sizes: &ArraySizes) -> (String, &'static str) {
        if self.per_ray(sizes) {
            (PER_RAY.file.to_string(), PER_RAY.source)
        } else {
            (format!("{}.wgsl", self.name), self.source)
        }
    }

    /// Whether `sizes` compiles this kernel from [`PER_RAY`].
    fn per_ray(&self, sizes: &ArraySizes) -> bool {
        sizes.ray_threads && self.name == PER_RAY.rule
    }

    /// How this kernel's threads sit in workgroups when compiled with `sizes`.
    pub fn grid(&self, sizes: &ArraySizes) -> Grid {
        if self.per_ray(sizes) { Grid::RayBlocks(sizes.ray_blocks()) } else { Grid::Entities }
    }

    /// Whether this kernel, compiled with `sizes`, calls a helper whose loads a subgroup's
    /// lanes share ([`SHARED_LOADS`]).
    pub fn shares_loads(&self, sizes: &ArraySizes) -> bool {
        let (_, source) = self.source(sizes);
        SHARED_LOADS.iter().any(|(function, _, _)| calls(source, function))
    }

    /// The body function's name, `<name>_at`.
    pub fn body(&self) -> String {
        format!("{}_at", self.name)
    }

    /// The shader file defines `<name>_at` and no entry point (neither `@compute` nor a
    /// function named like the kernel).
    fn check_source(&self, file: &str, source: &str, grid: Grid) -> anyhow::Result<()> {
        let (name, body) = (self.name, self.body());
        let defines = |f: &str| {
            source.lines().any(|l| {
                l.trim_start()
                    .strip_prefix("fn ")
                    .is_some_and(|r| r.trim_start().strip_prefix(f).is_some_and(|r| r.trim_start().starts_with('(')))
            })
        };
        if source.lines().any(|l| l.trim_start().starts_with("@compute")) || defines(name) {
            anyhow::bail!(
                "kernel {name}: shaders/{file} declares its own entry point; the entry `{name}` is generated \
                 (src/gpu/kernels.rs), the shader defines only `fn {body}(…)`"
            );
        }
        if !defines(&body) {
            let params = match (grid, self.threads) {
                (Grid::RayBlocks(_), _) => "f: u32, block: u32, lid: u32",
                (_, Threads::Factory) => "f: u32",
                _ => "f: u32, i: u32, id: u32",
            };
            anyhow::bail!(
                "kernel {name}: shaders/{file} defines no `fn {body}({params})`, the rule its generated entry point calls"
            );
        }
        Ok(())
    }

    /// `@compute fn <name>` of the per-ray `cast_rays` ([`Grid::RayBlocks`]): the
    /// workgroup's factory and block of lifters, the bounds check (the same for every
    /// thread of a workgroup, as the body's barriers need) and the call to `<name>_at`.
    fn ray_block_entry_point(&self) -> String {
        let (name, body) = (self.name, self.body());
        let indent = " ".repeat("fn (".len() + name.len());
        format!(
            "// Entry point generated by src/gpu/kernels.rs (Grid::RayBlocks): a workgroup per\n\
             // RAY_BLOCK_LIFTERS lifters of a factory, a thread per ray.\n\
             @compute @workgroup_size(RAY_BLOCK_THREADS)\n\
             fn {name}(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,\n\
             {indent}@builtin(local_invocation_index) lid: u32) {{\n    \
             let g = wid.y * groups.x + wid.x;\n    \
             if (g >= chunk.factories * RAY_BLOCKS) {{\n        return;\n    }}\n    \
             {body}(g / RAY_BLOCKS, g % RAY_BLOCKS, lid);\n}}\n"
        )
    }
}

/// One dispatch: one kernel, or consecutive kernels of the step order that the same
/// threads run one body after another ([`plan_passes`]), so that a step launches fewer
/// grids and the fused bodies share the thread's index arithmetic. The entry point of a
/// fused pass is named after its kernels joined by `_then_`.
#[derive(Clone)]
pub struct Pass<'a> {
    /// In step order; at least one.
    pub kernels: Vec<&'a Kernel>,
}

/// Whether `later` may run in the same thread right after `earlier`, with every rule's
/// guarantee that an entity writes only its own entries ([`rules`]) kept: unfused, every
/// thread of `earlier` finishes before any of `later` starts, so fused, no thread may
/// read what another thread's `earlier` writes, nor write what another's `earlier`
/// reads. A thread per factory sees only its own factory ([`rules`]), so factory kernels
/// always fuse; entity kernels fuse when neither reads a field the other writes
/// (`Modify` and `Own` count as both). Two that both `Write` one field may: `Write` is
/// every entry overwritten by its own entity's thread, so each thread still writes its
/// own entries in step order (`observe` and `cast_rays` write the parts of `obs`). So may
/// two that both `Own` one: each thread of either uses only its own entity's entries of
/// it, and no two threads' entries meet (`resolve_picks` and `drop_bricks`, on a lifter's
/// cargo and the brick it carries or wins). A per-ray `cast_rays` has workgroups of its
/// own and fuses with nothing.
pub fn may_follow(earlier: &Kernel, later: &Kernel, sizes: &ArraySizes) -> bool {
    if earlier.threads != later.threads || earlier.grid(sizes) != Grid::Entities || later.grid(sizes) != Grid::Entities
    {
        return false;
    }
    if earlier.threads == Threads::Factory {
        return true;
    }
    let reads = |b: &Binding| b.access != Access::Write;
    let writes = |b: &Binding| b.access != Access::Read;
    let private_to_each_thread = |e: &Binding, l: &Binding| e.access == Access::Own && l.access == Access::Own;
    !earlier.bindings.iter().any(|e| {
        later.bindings.iter().any(|l| {
            l.data == e.data && ((writes(e) && reads(l)) || (reads(e) && writes(l))) && !private_to_each_thread(e, l)
        })
    })
}

/// `order` in passes: each kernel joins the pass before it when it may follow every
/// kernel there ([`may_follow`]) and the pass then binds at most `max_storage` storage
/// buffers (the device's `max_storage_buffers_per_shader_stage`).
pub fn plan_passes<'a>(order: &[&'a Kernel], sizes: &ArraySizes, max_storage: u32) -> Vec<Pass<'a>> {
    let mut passes: Vec<Pass<'a>> = vec![];
    for &k in order {
        if let Some(last) = passes.last_mut() {
            let mut joined = last.clone();
            joined.kernels.push(k);
            if last.kernels.iter().all(|e| may_follow(e, k, sizes)) && joined.storage_buffers(sizes) <= max_storage {
                *last = joined;
                continue;
            }
        }
        passes.push(Pass::single(k));
    }
    passes
}

impl<'a> Pass<'a> {
    pub fn single(k: &'a Kernel) -> Self {
        Pass { kernels: vec![k] }
    }

    /// The kernels' names joined by `+`, as the profile names the pass.
    pub fn name(&self) -> String {
        self.names().join("+")
    }

    /// The generated entry point's name: the kernel's own for one kernel.
    pub fn entry(&self) -> String {
        self.names().join("_then_")
    }

    fn names(&self) -> Vec<&'static str> {
        self.kernels.iter().map(|k| k.name).collect()
    }

    pub fn threads(&self) -> Threads {
        self.kernels[0].threads
    }

    /// How the pass's threads sit in workgroups when compiled with `sizes`: the first
    /// kernel's layout, in workgroups of [`ArraySizes::staged_obs_rows`] where the pass
    /// writes observations and they are staged.
    pub fn grid(&self, sizes: &ArraySizes) -> Grid {
        match self.kernels[0].grid(sizes) {
            Grid::Entities if sizes.staged_obs_rows > 0 && self.written().any(|f| f == Field::Obs) => {
                Grid::ObsRows(sizes.staged_obs_rows)
            }
            grid => grid,
        }
    }

    /// Every kernel's bindings, each buffer once (read-write if any kernel writes it),
    /// `params` and `chunk` first.
    pub fn all_bindings(&self) -> Vec<(Buf, Access)> {
        let mut v = vec![(Buf::Params, Access::Read), (Buf::Chunk, Access::Read)];
        for b in self.kernels.iter().flat_map(|k| k.bindings) {
            let buf = Buf::from(b.data);
            match v.iter_mut().find(|(have, _)| *have == buf) {
                Some((_, access)) if *access != b.access => *access = Access::Modify,
                Some(_) => {}
                None => v.push((buf, b.access)),
            }
        }
        v
    }

    /// The fields some kernel of the pass writes.
    pub fn written(&self) -> impl Iterator<Item = Field> + '_ {
        self.kernels.iter().flat_map(|k| k.bindings).filter_map(|b| match (b.data, b.access) {
            (Data::State(f), Access::Write | Access::Modify | Access::Own) => Some(f),
            _ => None,
        })
    }

    pub fn storage_buffers(&self, sizes: &ArraySizes) -> u32 {
        self.all_bindings().iter().filter(|(b, _)| !b.is_uniform(sizes.uniform_scene)).count() as u32
    }

    /// The complete WGSL source: the generated prelude, the array sizes, the pass's
    /// binding declarations, the shared helpers, each kernel's own file and the generated
    /// entry point. Fails, naming the kernel, when a file declares an entry point itself
    /// or lacks its body function, or when kernels of other grids share a pass.
    pub fn compose(&self, sizes: &ArraySizes) -> anyhow::Result<String> {
        let grid = self.grid(sizes);
        let mut sources = vec![];
        for k in &self.kernels {
            let (file, source) = k.source(sizes);
            k.check_source(&file, source, k.grid(sizes))?;
            anyhow::ensure!(
                !indexes_obs(source),
                "kernel {}: shaders/{file} indexes `obs` itself; write observations through `put_obs`, which \
                 `skip_obs_stores` replaces",
                k.name
            );
            if let Some(a) = indexes_scene(source) {
                anyhow::bail!(
                    "kernel {}: shaders/{file} indexes `{array}` itself; read it through `{array}_at`, which reads \
                     a uniform buffer's words where the array is in one",
                    k.name,
                    array = a.name()
                );
            }
            anyhow::ensure!(
                self.kernels.len() == 1 || (k.grid(sizes) == Grid::Entities && k.threads == self.threads()),
                "pass {}: kernel {} runs on other threads than the pass, so it cannot be fused",
                self.name(),
                k.name
            );
            sources.push(source);
        }
        let mut s = wgsl_prelude();
        let workgroup = match grid {
            Grid::ObsRows(rows) => rows,
            _ => WORKGROUP,
        };
        s.push_str(&format!("const WORKGROUP: u32 = {workgroup}u;\n"));
        s.push_str(&sizes.wgsl());
        s.push_str("\n// Bindings of this pass (src/gpu/kernels.rs).\n");
        for (b, access) in self.all_bindings() {
            let space = if b.is_uniform(sizes.uniform_scene) {
                "uniform".to_string()
            } else {
                format!("storage, {}", if access == Access::Read { "read" } else { "read_write" })
            };
            s.push_str(&format!(
                "@group(0) @binding({}) var<{space}> {}: {};\n",
                b.binding(),
                b.wgsl_name(sizes.uniform_scene),
                b.wgsl_type(sizes.uniform_scene)
            ));
        }
        s.push_str("\n// Element i of each scenario array bound (src/gpu/buffers.rs scene_accessor).\n");
        for (b, _) in self.all_bindings() {
            if let Buf::Scene(a) = b {
                s.push_str(&scene_accessor(a, sizes.uniform_scene(a)));
            }
        }
        s.push_str("\n// Per-factory strides (src/sim/state.rs).\n");
        s.push_str(&wgsl_strides());
        s.push('\n');
        s.push_str(COMMON);
        // Each helper file that the kernels call, or that a helper they include calls.
        let candidates: Vec<(&str, &str)> = HELPERS
            .iter()
            .copied()
            .chain(
                SHARED_LOADS
                    .iter()
                    .map(|&(function, shared, plain)| (function, if sizes.subgroup_loads { shared } else { plain })),
            )
            .chain([SHARE])
            .collect();
        let mut helpers: Vec<(&str, &str)> = vec![];
        while let Some(&next) = candidates.iter().find(|(function, file)| {
            !helpers.iter().any(|(_, have)| std::ptr::eq(*have, *file))
                && sources.iter().chain(helpers.iter().map(|(_, have)| have)).any(|source| calls(source, function))
        }) {
            helpers.push(next);
        }
        for (function, helper) in &helpers {
            anyhow::ensure!(
                !indexes_obs(helper),
                "pass {}: the helper file of `{function}` (shaders/lib) indexes `obs` itself; write observations \
                 through `put_obs`",
                self.name()
            );
            if let Some(a) = indexes_scene(helper) {
                anyhow::bail!(
                    "pass {}: the helper file of `{function}` (shaders/lib) indexes `{array}` itself; read it \
                     through `{array}_at`",
                    self.name(),
                    array = a.name()
                );
            }
            s.push('\n');
            s.push_str(helper);
        }
        let puts_obs =
            sources.iter().chain(helpers.iter().map(|(_, helper)| helper)).any(|source| source.contains("put_obs("));
        if puts_obs {
            anyhow::ensure!(
                !(sizes.skip_obs_stores && grid != Grid::Entities),
                "pass {}: skipping the observation stores times the default layouts only, not a thread per ray \
                 nor staged stores",
                self.name()
            );
            anyhow::ensure!(
                sizes.staged_obs_rows == 0 || matches!(grid, Grid::ObsRows(_)),
                "pass {}: observation stores are staged for a thread per lifter only, not a thread per ray: \
                 drop --ray-threads or --stage-obs-stores",
                self.name()
            );
            s.push('\n');
            s.push_str(&sizes.put_obs());
        }
        for source in sources {
            s.push('\n');
            s.push_str(source);
        }
        if let Some(sharing) = self.kernels.iter().find(|k| k.shares_loads(sizes)) {
            anyhow::ensure!(
                grid == Grid::Entities && self.threads() != Threads::Factory,
                "pass {}: kernel {} shares its loads between the lanes of a subgroup, which needs a thread per \
                 entity in workgroups of WORKGROUP, not {:?} threads in {grid:?}",
                self.name(),
                sharing.name,
                self.threads()
            );
            s.push_str(
                "\n// Whether the thread's entity lies in the chunk (src/gpu/kernels.rs Kernel::shares_loads): the\n\
                 // threads past it run too, as the chunk's last entity, and write nothing.\n\
                 var<private> in_chunk: bool;\n",
            );
        }
        s.push('\n');
        s.push_str(&match grid {
            Grid::Entities => self.entry_point(puts_obs && sizes.skip_obs_stores, sizes),
            Grid::ObsRows(_) => self.staged_obs_entry_point(),
            Grid::RayBlocks(_) => self.kernels[0].ray_block_entry_point(),
        });
        Ok(sizes.counted(&s))
    }

    /// `@compute fn <entry>`: the thread's index, the bounds check that the threads
    /// imply, and the call to each kernel's `<name>_at` in turn. Where a kernel shares its
    /// loads between a subgroup's lanes ([`Kernel::shares_loads`]), every thread runs
    /// that kernel's body, those past the chunk as its last entity with `in_chunk` false
    /// (the kernel writes only where it is true), and the other kernels' bodies only inside
    /// the chunk; with [`ArraySizes::subgroup_loads`] it also takes the subgroup's lane and
    /// size.
    fn entry_point(&self, store_obs_sum: bool, sizes: &ArraySizes) -> String {
        let (name, threads) = (self.entry(), self.threads());
        let indent = " ".repeat("fn (".len() + name.len());
        let sharing = self.kernels.iter().any(|k| k.shares_loads(sizes));
        let lanes = if sharing && sizes.subgroup_loads {
            format!(",\n{indent}@builtin(subgroup_invocation_id) lane: u32, @builtin(subgroup_size) lanes: u32")
        } else {
            String::new()
        };
        let mut s = format!(
            "// Entry point generated by src/gpu/kernels.rs (Threads::{threads:?}): one thread per {}.\n\
             @compute @workgroup_size(WORKGROUP)\n\
             fn {name}(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,\n\
             {indent}@builtin(local_invocation_index) lid: u32{lanes}) {{\n",
            what(threads),
        );
        // A factory's thread is its own index; an entity's thread also needs the count per
        // factory, to split its index into (factory, entity).
        let (index, count, limit, args) = match threads {
            Threads::Factory => ("f", None, "chunk.factories", "f"),
            _ => ("id", Some(wgsl_count(threads)), "chunk.factories * n", "id / n, id % n, id"),
        };
        let count_line = count.map(|n| format!("    let n = {n};\n")).unwrap_or_default();
        let mut store = format!("obs[{index}] = obs_sum;");
        if sharing {
            s.push_str(&count_line);
            s.push_str(&format!(
                "    let limit = {limit};\n    if (limit == 0u) {{\n        return;\n    }}\n    \
                 let raw = thread_index(wid, groups, lid);\n    in_chunk = raw < limit;\n    \
                 let {index} = min(raw, limit - 1u);\n"
            ));
            if sizes.subgroup_loads {
                s.push_str("    subgroup_lane = lane;\n    subgroup_lanes = lanes;\n");
            }
            for k in &self.kernels {
                let call = format!("{}({args});", k.body());
                s.push_str(&if k.shares_loads(sizes) {
                    format!("    {call}\n")
                } else {
                    format!("    if (in_chunk) {{\n        {call}\n    }}\n")
                });
            }
            store = format!("if (in_chunk) {{\n        {store}\n    }}");
        } else {
            s.push_str(&format!("    let {index} = thread_index(wid, groups, lid);\n"));
            s.push_str(&count_line);
            s.push_str(&format!("    if ({index} >= {limit}) {{\n        return;\n    }}\n"));
            for k in &self.kernels {
                s.push_str(&format!("    {}({args});\n", k.body()));
            }
        }
        if store_obs_sum {
            s.push_str(&format!("    {store}\n"));
        }
        s.push_str("}\n");
        s
    }

    /// The entry point of a pass whose observations are staged ([`Grid::ObsRows`]): every
    /// thread of the workgroup reaches the barrier, so the bounds check skips the bodies
    /// instead of returning; then the workgroup's rows in the chunk are stored, word `e`
    /// of them by thread `e % WORKGROUP`.
    fn staged_obs_entry_point(&self) -> String {
        let (name, threads) = (self.entry(), self.threads());
        let indent = " ".repeat("fn (".len() + name.len());
        let mut s = format!(
            "// Entry point generated by src/gpu/kernels.rs (Grid::ObsRows): one thread per {}, the\n\
             // workgroup's observation rows staged and stored together.\n\
             @compute @workgroup_size(WORKGROUP)\n\
             fn {name}(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,\n\
             {indent}@builtin(local_invocation_index) lid: u32) {{\n    \
             let id = thread_index(wid, groups, lid);\n    \
             let n = {};\n    \
             let limit = chunk.factories * n;\n    \
             let first = id - lid;\n    \
             obs_stage_start = first * STAGED_OBS_LEN;\n    \
             if (id < limit) {{\n",
            what(threads),
            wgsl_count(threads),
        );
        for k in &self.kernels {
            s.push_str(&format!("        {}(id / n, id % n, id);\n", k.body()));
        }
        s.push_str(
            "    }\n    \
             workgroupBarrier();\n    \
             let words = (min(first + WORKGROUP, max(first, limit)) - first) * STAGED_OBS_LEN;\n    \
             for (var e = lid; e < words; e += WORKGROUP) {\n        \
             obs[obs_stage_start + e] = obs_stage[e];\n    \
             }\n}\n",
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernel_with(source: &'static str, threads: Threads) -> Kernel {
        Kernel { name: "try_rule", source, threads, bindings: &[] }
    }

    /// The default step's fused pass that writes the observations.
    fn observation_pass() -> Pass<'static> {
        Pass { kernels: ["observe", "cast_rays", "mask_moves"].map(|k| kernel(k).unwrap()).to_vec() }
    }

    /// Every observation goes through `put_obs`: a store by default; with the stores
    /// skipped, an add to the thread's sum, stored once at the end of the pass's entry.
    /// A shader that indexes `obs` itself is refused by name.
    #[test]
    fn observations_are_written_through_put_obs() {
        let skip = ArraySizes { skip_obs_stores: true, ..ArraySizes::MAX };
        let pass = observation_pass();
        let stored = pass.compose(&ArraySizes::MAX).unwrap();
        assert!(stored.contains("fn put_obs(at: u32, v: f32) {\n    obs[at] = v;\n}") && !stored.contains("obs_sum"));
        let summed = pass.compose(&skip).unwrap();
        assert!(summed.contains("    obs_sum += v;\n") && !summed.contains("obs[at]"), "{summed}");
        assert!(summed.ends_with("    mask_moves_at(id / n, id % n, id);\n    obs[id] = obs_sum;\n}\n"), "{summed}");
        // Only passes that write observations get put_obs, through a helper too.
        assert!(kernel("cast_rays").unwrap().compose(&skip).unwrap().contains("    obs_sum += v;\n"));
        let owners = kernel("assign_owners").unwrap().compose(&skip).unwrap();
        assert!(!owners.contains("put_obs") && !owners.contains("obs_sum"));
        let per_ray = ArraySizes { ray_threads: true, ..skip };
        let e = format!("{:#}", kernel("cast_rays").unwrap().compose(&per_ray).unwrap_err());
        assert!(e.contains("pass cast_rays: skipping the observation stores times the default layouts only"), "{e}");
        let direct = kernel_with("fn try_rule_at(f: u32, i: u32, id: u32) {\n    obs[id] = 1.0;\n}\n", Threads::Lifter);
        let e = format!("{:#}", direct.compose(&ArraySizes::MAX).unwrap_err());
        assert!(e.contains("kernel try_rule: shaders/try_rule.wgsl indexes `obs` itself"), "{e}");
        assert!(!indexes_obs("let nobs[0]") && indexes_obs("x = obs[0];") && indexes_obs("(obs[1])"));
    }

    /// A scenario array is read through its accessor: an index into storage, or its
    /// words in a uniform buffer, each field at its offset and bitcast to its type. A
    /// shader that indexes one itself is refused by name.
    #[test]
    fn scenario_arrays_are_read_through_their_accessors() {
        let resolve = kernel("resolve_moves").unwrap();
        let storage = resolve.compose(&ArraySizes::MAX).unwrap();
        assert!(storage.contains("var<storage, read> move_grid: array<u32>;"), "{storage}");
        assert!(storage.contains("fn move_grid_at(i: u32) -> u32 {\n    return move_grid[i];\n}"), "{storage}");
        let all = ArraySizes { uniform_scene: u32::MAX, ..ArraySizes::MAX };
        let uniform = resolve.compose(&all).unwrap();
        assert!(uniform.contains("var<uniform> move_grid_words: array<vec4<u32>, 4096>;"), "{uniform}");
        assert!(uniform.contains("    return move_grid_words[(i) / 4u][(i) % 4u];"), "{uniform}");
        // StaticBox is 5 words: x0..y1 as i32, then the kind as u32.
        assert!(
            uniform.contains(
                "    let w = i * 5u;\n    return StaticBox(bitcast<i32>(boxes_words[(w + 0u) / 4u][(w + 0u) % 4u]), "
            ) && uniform.contains(", boxes_words[(w + 4u) / 4u][(w + 4u) % 4u]);"),
            "{uniform}"
        );
        assert!(!uniform.contains("var<storage, read> move_grid") && !uniform.contains("move_grid["), "{uniform}");
        // One array in a uniform buffer, the others where they were.
        let grid_only = ArraySizes { uniform_scene: 1 << SceneArray::MoveGrid as u32, ..ArraySizes::MAX };
        let mixed = resolve.compose(&grid_only).unwrap();
        assert!(
            mixed.contains("var<uniform> move_grid_words") && mixed.contains("var<storage, read> boxes:"),
            "{mixed}"
        );
        let rays = kernel("cast_rays").unwrap().compose(&all).unwrap();
        assert!(rays.contains("    return bitcast<vec4<f32>>(ray_dirs_words[i]);"), "{rays}");
        let direct =
            kernel_with("fn try_rule_at(f: u32, i: u32, id: u32) {\n    let b = boxes[id];\n}\n", Threads::Lifter);
        let e = format!("{:#}", direct.compose(&ArraySizes::MAX).unwrap_err());
        assert!(
            e.contains("kernel try_rule: shaders/try_rule.wgsl indexes `boxes` itself; read it through `boxes_at`"),
            "{e}"
        );
        assert_eq!(indexes_scene("let b = boxes_at(0); let c = nboxes[1];"), None);
        assert_eq!(indexes_scene("let t = (trucks[k]);"), Some(SceneArray::Trucks));
    }

    /// `Kernel::shares_loads` looks for the shared-load functions in a kernel's own file,
    /// so no other helper may call one: its pass would get the plain entry point, and the
    /// shuffles would read lanes that do not run.
    #[test]
    fn only_kernels_call_the_shared_loads() {
        for (name, helper) in HELPERS.iter().chain([&SHARE]) {
            for (function, _, _) in SHARED_LOADS {
                assert!(!calls(helper, function), "the helper file of {name} calls {function}");
            }
        }
        assert!(calls("    let o = nearest_active_shared(f, at);", "nearest_active_shared"));
    }

    /// A kernel that shares its loads between a subgroup's lanes runs in every thread of
    /// the dispatch, those past the chunk as its last entity and with `in_chunk` false,
    /// while a kernel fused with it still runs inside the chunk only. Without subgroups
    /// the same kernel compiles with no subgroup builtin or operation.
    #[test]
    fn shared_loads_keep_every_lane_of_a_subgroup_running() {
        let shared = ArraySizes { subgroup_loads: true, ..ArraySizes::MAX };
        let src = kernel("assign_owners").unwrap().compose(&shared).unwrap();
        for line in [
            "@builtin(subgroup_invocation_id) lane: u32, @builtin(subgroup_size) lanes: u32) {",
            "    if (limit == 0u) {\n        return;\n    }\n    let raw = thread_index(wid, groups, lid);\n    \
             in_chunk = raw < limit;\n    let id = min(raw, limit - 1u);\n    subgroup_lane = lane;\n    \
             subgroup_lanes = lanes;\n    assign_owners_at(id / n, id % n, id);\n}",
            "var<private> in_chunk: bool;",
            "subgroupShuffle(",
        ] {
            assert!(src.contains(line), "{line:?} not in\n{src}");
        }
        let plain = kernel("assign_owners").unwrap().compose(&ArraySizes::MAX).unwrap();
        assert!(!plain.contains("@builtin(subgroup") && !plain.contains("subgroupShuffle("), "{plain}");
        assert!(
            plain.contains("fn nearest_active(") && plain.contains("best[k] = nearest_active(f, points[k]);"),
            "{plain}"
        );
        assert!(plain.contains("    let id = min(raw, limit - 1u);\n    assign_owners_at(id / n, id % n, id);\n}"));

        let sharing = kernel_with(
            "fn try_rule_at(f: u32, i: u32, id: u32) {\n    nearest_active_shared(f, array(pos[id], pos[id], pos[id], pos[id]));\n}\n",
            Threads::Lifter,
        );
        let other = Kernel {
            name: "then_rule",
            ..kernel_with("fn then_rule_at(f: u32, i: u32, id: u32) {\n}\n", Threads::Lifter)
        };
        let pass = Pass { kernels: vec![&other, &sharing] }.compose(&shared).unwrap();
        assert!(
            pass.contains("    if (in_chunk) {\n        then_rule_at(id / n, id % n, id);\n    }\n    try_rule_at(id / n, id % n, id);\n}"),
            "{pass}"
        );
        let untouched = kernel("assign_partitions").unwrap().compose(&shared).unwrap();
        assert!(
            !untouched.contains("in_chunk") && untouched.contains("    if (id >= chunk.factories * n) {"),
            "{untouched}"
        );

        let per_factory = kernel_with(
            "fn try_rule_at(f: u32) {\n    nearest_active_shared(f, array<Vec2i, 4>());\n}\n",
            Threads::Factory,
        );
        let e = per_factory.compose(&shared).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule shares its loads") && e.contains("Factory"), "{e}");
    }

    /// With staged stores, the pass that writes observations runs workgroups of the staged
    /// rows, writes into the workgroup's stage and stores the rows after a barrier that
    /// every thread reaches; other passes keep their workgroups and store nothing so.
    #[test]
    fn staged_observations_are_stored_by_the_workgroup() {
        let staged = ArraySizes { staged_obs_rows: 6, ..ArraySizes::MAX };
        let pass = observation_pass();
        assert_eq!(pass.grid(&staged), Grid::ObsRows(6));
        assert_eq!(pass.grid(&ArraySizes::MAX), Grid::Entities);
        assert_eq!(Grid::ObsRows(6).workgroups(6, 11), 11);
        let src = pass.compose(&staged).unwrap();
        assert!(src.contains("const WORKGROUP: u32 = 6u;\n"), "{src}");
        assert!(src.contains(&format!("var<workgroup> obs_stage: array<f32, {}>;", 6 * staged.obs_len())), "{src}");
        assert!(src.contains("    obs_stage[at - obs_stage_start] = v;\n") && !src.contains("obs[at]"), "{src}");
        let entry = &src[src.find("fn observe_then_cast_rays_then_mask_moves(").unwrap()..];
        assert!(!entry.contains("return"), "a thread that returns would miss the barrier: {entry}");
        let (bodies, stores) = entry.split_once("workgroupBarrier();").unwrap();
        assert!(bodies.contains("    if (id < limit) {\n        observe_at(id / n, id % n, id);\n"), "{entry}");
        assert!(bodies.contains("        mask_moves_at(id / n, id % n, id);\n    }\n"), "{entry}");
        // Only the rows inside the chunk: none for a workgroup past its end, which the
        // two-dimensional fold launches (kernels-tests run that case against the CPU).
        assert!(stores.contains("let words = (min(first + WORKGROUP, max(first, limit)) - first) * STAGED_OBS_LEN;"));
        assert!(stores.contains("obs[obs_stage_start + e] = obs_stage[e];"), "{entry}");
        let owners = kernel("assign_owners").unwrap();
        assert_eq!(Pass::single(owners).grid(&staged), Grid::Entities);
        let src = owners.compose(&staged).unwrap();
        assert!(src.contains("const WORKGROUP: u32 = 64u;\n") && !src.contains("obs_stage"), "{src}");
        let e = format!(
            "{:#}",
            kernel("cast_rays").unwrap().compose(&ArraySizes { ray_threads: true, ..staged }).unwrap_err()
        );
        assert!(e.contains("pass cast_rays: observation stores are staged for a thread per lifter only"), "{e}");
    }

    #[test]
    fn every_kernel_composes_with_one_generated_entry() {
        for k in KERNELS {
            let src = k.compose(&ArraySizes::MAX).unwrap();
            assert_eq!(src.matches("@compute").count(), 1, "kernel {}", k.name);
            assert!(src.contains(&format!("\nfn {}(@builtin(workgroup_id)", k.name)), "kernel {}", k.name);
        }
    }

    /// With constant counts, every use of the counted `params` fields, in the rules, the
    /// helpers, the strides and the entry points, is the constant; a longer name that
    /// begins with one (`params.lifter_radius`) is left as it is.
    #[test]
    fn constant_counts_replace_every_counted_field_and_only_those() {
        let counted = ArraySizes { constant_counts: true, ..ArraySizes::MAX };
        let mut replaced = 0;
        for k in KERNELS {
            let (plain, src) = (k.compose(&ArraySizes::MAX).unwrap(), k.compose(&counted).unwrap());
            for (field, constant) in COUNTED {
                assert!(
                    !src.contains(&format!("{field} ")) && !src.contains(&format!("{field};")),
                    "kernel {}",
                    k.name
                );
                replaced += plain.matches(field).count() - src.matches(field).count();
                assert!(src.matches(constant).count() >= plain.matches(field).count(), "kernel {}", k.name);
            }
        }
        assert!(replaced > 30, "only {replaced} uses of the counted fields were replaced");
        let src = kernel_with(
            "fn try_rule_at(f: u32) {\n    let r = params.lifter_radius + params.rays_x + params.rays;\n}\n",
            Threads::Factory,
        )
        .compose(&counted)
        .unwrap();
        assert!(src.contains("let r = params.lifter_radius + params.rays_x + COUNT_RAYS;"), "{src}");
    }

    /// The per-ray `cast_rays`'s workgroups hold whole lifters, at most 256 threads in
    /// warps of 32, and cover every lifter; only `cast_rays` is laid out so.
    #[test]
    fn a_thread_per_ray_lays_whole_lifters_into_workgroups() {
        let blocks = |lifters, rays| ArraySizes { lifters, rays, ray_threads: true, ..ArraySizes::MAX }.ray_blocks();
        let b = |lifters, threads, blocks| RayBlocks { lifters, threads, blocks };
        assert_eq!(blocks(6, 16), b(6, 96, 1));
        assert_eq!(blocks(64, 16), b(16, 256, 4));
        assert_eq!(blocks(64, 64), b(4, 256, 16));
        assert_eq!(blocks(6, 5), b(6, 32, 1));
        assert_eq!(blocks(4, 12), b(4, 64, 1));
        assert_eq!(blocks(1, 1), b(1, 32, 1));
        assert_eq!(blocks(3, 0), b(3, 32, 1));
        assert_eq!(blocks(5, 60), b(4, 256, 2));
        for lifters in 1..=64 {
            for rays in 0..=64 {
                let r = blocks(lifters, rays);
                assert!(r.threads <= MAX_RAY_BLOCK_THREADS && r.threads % 32 == 0, "{lifters} × {rays}: {r:?}");
                assert!(
                    r.lifters * rays.max(1) <= r.threads && r.lifters * r.blocks >= lifters,
                    "{lifters} × {rays}: {r:?}"
                );
                assert!(r.lifters * (r.blocks - 1) < lifters, "{lifters} × {rays}: an empty block, {r:?}");
            }
        }
        assert_eq!(Grid::RayBlocks(b(16, 256, 4)).workgroups(64, 10), 40);
        assert_eq!(Grid::Entities.workgroups(6, 11), 2);

        let per_ray = ArraySizes { ray_threads: true, ..ArraySizes::MAX };
        for k in KERNELS {
            let (plain, src) = (k.compose(&ArraySizes::MAX).unwrap(), k.compose(&per_ray).unwrap());
            if k.name == "cast_rays" {
                assert_eq!(k.grid(&per_ray), Grid::RayBlocks(per_ray.ray_blocks()));
                assert!(src.contains("@compute @workgroup_size(RAY_BLOCK_THREADS)\nfn cast_rays("), "{src}");
                assert!(src.contains("cast_rays_at(g / RAY_BLOCKS, g % RAY_BLOCKS, lid);"), "{src}");
                assert!(src.contains("var<workgroup> tile") && !plain.contains("var<workgroup>"));
            } else {
                assert_eq!(k.grid(&per_ray), Grid::Entities, "kernel {}", k.name);
                assert_eq!(src, plain, "kernel {}", k.name);
            }
        }
    }

    fn names(passes: &[Pass]) -> Vec<String> {
        passes.iter().map(Pass::name).collect()
    }

    /// One step's kernels then the observations (the order of `KERNELS`): the two pick
    /// kernels fuse (each lifter's own entries and brick), the factory kernels do, and so
    /// do the three observation kernels that read nothing another writes; with a per-ray
    /// `cast_rays` its neighbours stay apart. Whatever the storage limit, a plan keeps
    /// every kernel once, in order, and no fused pass binds more.
    #[test]
    fn the_step_fuses_the_picks_the_factory_kernels_and_the_observations() {
        let order: Vec<&Kernel> = KERNELS.iter().collect();
        let plan = plan_passes(&order, &ArraySizes::MAX, u32::MAX);
        assert_eq!(
            names(&plan),
            [
                "advance_machines",
                "advance_humans",
                "propose_moves",
                "resolve_moves",
                "commit_moves",
                "choose_picks",
                "resolve_picks+drop_bricks",
                "apply_faults+advance_clock+reset_factories",
                "assign_owners",
                "assign_partitions",
                "observe+cast_rays+mask_moves"
            ]
        );
        let per_ray = ArraySizes { ray_threads: true, ..ArraySizes::MAX };
        assert_eq!(names(&plan_passes(&order, &per_ray, u32::MAX))[10..], ["observe", "cast_rays", "mask_moves"]);
        let all: Vec<&str> = KERNELS.iter().map(|k| k.name).collect();
        let mut fused_at = vec![];
        for max in [0, 8, 12, 16, 18, 20, 24, u32::MAX] {
            let plan = plan_passes(&order, &ArraySizes::MAX, max);
            let flat: Vec<&str> = plan.iter().flat_map(|p| p.names()).collect();
            assert_eq!(flat, all, "at most {max} storage buffers");
            for p in plan.iter().filter(|p| p.kernels.len() > 1) {
                assert!(
                    p.storage_buffers(&ArraySizes::MAX) <= max,
                    "{} binds {} > {max}",
                    p.name(),
                    p.storage_buffers(&ArraySizes::MAX)
                );
            }
            fused_at.push(plan.len());
        }
        assert_eq!(fused_at[0], KERNELS.len(), "nothing fuses where no pass may bind more");
        assert!(fused_at.windows(2).all(|w| w[0] >= w[1]) && fused_at[0] > fused_at[7], "{fused_at:?}");
    }

    /// Fused, every thread runs `earlier` then `later` for its own entity, so a later
    /// kernel may not read what an earlier one writes for other entities, nor overwrite
    /// what an earlier one reads of them.
    #[test]
    fn a_kernel_that_reads_or_overwrites_what_another_thread_uses_is_not_fused() {
        let (k, m) = (|n| kernel(n).unwrap(), &ArraySizes::MAX);
        // resolve_moves reads every lifter's proposal; commit_moves moves the lifters whose
        // positions the other threads' resolve_moves read; observe reads the cells.
        assert!(!may_follow(k("propose_moves"), k("resolve_moves"), m));
        assert!(!may_follow(k("resolve_moves"), k("commit_moves"), m));
        assert!(!may_follow(k("assign_partitions"), k("observe"), m));
        // Both write `obs`, each its own part of it; a thread per factory sees only its own.
        assert!(may_follow(k("observe"), k("cast_rays"), m));
        assert!(may_follow(k("apply_faults"), k("reset_factories"), m));
        // A lifter's cargo, reward and counters, and the brick it wins or holds.
        assert!(may_follow(k("resolve_picks"), k("drop_bricks"), m));
        // choose_picks reads every floor brick, which another thread's resolve_picks may win.
        assert!(!may_follow(k("choose_picks"), k("resolve_picks"), m));
        // Other threads.
        assert!(!may_follow(k("drop_bricks"), k("apply_faults"), m));
        assert!(!may_follow(k("assign_owners"), k("assign_partitions"), m));

        // Each conflict alone, between kernels that share nothing else.
        const READ: &[Binding] = &[Field::Pos.read()];
        const WRITE: &[Binding] = &[Field::Pos.write()];
        const MODIFY: &[Binding] = &[Field::Pos.modify()];
        const OWN: &[Binding] = &[Field::Pos.own()];
        const OBS: &[Binding] = &[Field::Obs.write()];
        let lifter = |bindings| Kernel { name: "try_rule", source: "", threads: Threads::Lifter, bindings };
        let (reads_pos, writes_pos, moves, writes_obs) = (lifter(READ), lifter(WRITE), lifter(MODIFY), lifter(OBS));
        let owns_pos = lifter(OWN);
        assert!(!may_follow(&reads_pos, &writes_pos, m), "a write after another thread's read");
        assert!(!may_follow(&writes_pos, &reads_pos, m), "a read after another thread's write");
        assert!(!may_follow(&moves, &moves, m), "a field both read and written");
        assert!(may_follow(&owns_pos, &owns_pos, m), "entries no other thread touches");
        for other in [&reads_pos, &writes_pos, &moves] {
            assert!(!may_follow(&owns_pos, other, m) && !may_follow(other, &owns_pos, m), "{:?}", other.bindings);
        }
        assert!(may_follow(&reads_pos, &reads_pos, m) && may_follow(&writes_obs, &writes_obs, m));
        assert!(may_follow(&reads_pos, &writes_obs, m) && may_follow(&writes_obs, &moves, m));
        let factory = |bindings| Kernel { threads: Threads::Factory, ..lifter(bindings) };
        assert!(may_follow(&factory(READ), &factory(WRITE), m));
    }

    /// A fused pass declares each buffer once, read-write where any kernel writes it, and
    /// its one entry point calls every body in step order after one bounds check.
    #[test]
    fn a_fused_pass_binds_the_union_and_calls_each_body_in_turn() {
        let pass = Pass { kernels: ["observe", "cast_rays", "mask_moves"].map(|n| kernel(n).unwrap()).to_vec() };
        let src = pass.compose(&ArraySizes::MAX).unwrap();
        assert_eq!(src.matches("@compute").count(), 1);
        let entry = &src[src.find("@compute").unwrap()..];
        assert!(entry.contains("fn observe_then_cast_rays_then_mask_moves(@builtin(workgroup_id)"), "{entry}");
        let calls = "    observe_at(id / n, id % n, id);\n    cast_rays_at(id / n, id % n, id);\n    mask_moves_at(id / n, id % n, id);\n}\n";
        assert!(entry.ends_with(calls) && entry.matches("return;").count() == 1, "{entry}");
        assert_eq!(src.matches("var<storage, read_write> obs:").count(), 1);
        assert_eq!(src.matches("var<storage, read> pos:").count(), 1);
        assert!(src.contains("var<storage, read_write> unsafe_moves:"), "{src}");
        assert_eq!(src.matches("\nfn ray_box(").count(), 1, "a helper is included once");
        let bound: Vec<Buf> = pass.all_bindings().iter().map(|(b, _)| *b).collect();
        for k in &pass.kernels {
            assert!(k.all_bindings().iter().all(|(b, _)| bound.contains(b)), "kernel {}", k.name);
        }
        let e = Pass { kernels: vec![kernel("observe").unwrap(), kernel("assign_owners").unwrap()] }
            .compose(&ArraySizes::MAX)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pass observe+assign_owners: kernel assign_owners runs on other threads"), "{e}");
    }

    #[test]
    fn generated_entry_checks_bounds_and_calls_the_body() {
        let src = kernel_with("fn try_rule_at(f: u32, g: u32, id: u32) {\n}\n", Threads::BrickGroup)
            .compose(&ArraySizes::MAX)
            .unwrap();
        let entry = &src[src.find("@compute").unwrap()..];
        assert!(entry.contains("fn try_rule(@builtin(workgroup_id) wid: vec3<u32>"));
        assert!(entry.contains("\n            @builtin(local_invocation_index) lid: u32) {\n"));
        assert!(entry.contains(
            "let n = (params.bricks + BRICK_GROUP - 1u) / BRICK_GROUP;\n    if (id >= chunk.factories * n) {"
        ));
        assert!(entry.contains("try_rule_at(id / n, id % n, id);"));
        let src = kernel_with("fn try_rule_at(f: u32) {\n}\n", Threads::Factory).compose(&ArraySizes::MAX).unwrap();
        assert!(src.contains("if (f >= chunk.factories) {\n        return;\n    }\n    try_rule_at(f);\n}\n"));
    }

    #[test]
    fn a_shader_without_its_body_is_refused_by_name() {
        let e = kernel_with("fn try_rule_body(f: u32, i: u32, id: u32) {\n}\n", Threads::Lifter)
            .compose(&ArraySizes::MAX)
            .unwrap_err()
            .to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32, i: u32, id: u32)`"), "{e}");
        let e = kernel_with("", Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("no `fn try_rule_at(f: u32)`"), "{e}");
    }

    #[test]
    fn a_shader_with_its_own_entry_is_refused_by_name() {
        let own = "@compute @workgroup_size(WORKGROUP)\nfn try_rule(@builtin(workgroup_id) wid: vec3<u32>) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(own, Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
        let plain = "fn try_rule(f: u32) {\n}\nfn try_rule_at(f: u32) {\n}\n";
        let e = kernel_with(plain, Threads::Factory).compose(&ArraySizes::MAX).unwrap_err().to_string();
        assert!(e.contains("kernel try_rule") && e.contains("declares its own entry point"), "{e}");
    }
}

#[cfg(test)]
mod files {
    /// `shaders/` holds one file per rule and nothing else (helpers live in `shaders/lib/`),
    /// so a shader cannot be left behind when its rule goes.
    #[test]
    fn every_shader_file_is_a_rule() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        let mut stray = vec![];
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                continue;
            }
            let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
            if path.extension().is_none_or(|e| e != "wgsl") || crate::sim::rules::rule(&name).is_none() {
                stray.push(path.display().to_string());
            }
        }
        assert!(stray.is_empty(), "files in shaders/ that are no rule of sim::rules: {stray:?}");
    }

    /// `shaders/variants/` holds the other layouts of a rule's kernel that `kernels.rs`
    /// compiles, and nothing else, each named after its rule.
    #[test]
    fn every_variant_file_is_compiled() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/variants");
        let files: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| format!("variants/{}", e.unwrap().file_name().to_string_lossy()))
            .collect();
        assert_eq!(files, [super::PER_RAY.file], "files in shaders/variants/");
        assert!(super::PER_RAY.file.starts_with(&format!("variants/{}_", super::PER_RAY.rule)));
        assert!(crate::sim::rules::rule(super::PER_RAY.rule).is_some());
    }
}
