//! What a pass is compiled with besides its kernels: the scenario's array sizes and the
//! layout options ([`ArraySizes`]), and how its threads sit in workgroups ([`Grid`]).

use super::scan::replace_whole;
use crate::gpu::buffers::scene_in_uniform;
use crate::gpu::options::ObsStores;
use crate::sim::consts::{MAX_LIFTERS, MAX_NEIGHBOUR_SLOTS, MAX_RAYS, obs_len};
use crate::sim::scenario::{Scenario, SceneArray};

/// Threads per workgroup of every kernel (`WORKGROUP` in the shaders).
pub const WORKGROUP: u32 = 64;

/// Threads per workgroup of the per-ray `cast_rays` at most: what wgpu's default limits
/// (`max_compute_invocations_per_workgroup`) let every adapter run.
pub const MAX_RAY_BLOCK_THREADS: u32 = 256;

/// How a kernel's threads sit in workgroups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grid {
    /// [`WORKGROUP`] threads per workgroup, one per entity of the kernel's [`Threads`], the
    /// factories' threads one after another.
    ///
    /// [`Threads`]: crate::sim::rules::Threads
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
    /// a driver may unroll them and divide by a constant
    /// ([`GpuLayout::constant_counts`](crate::gpu::GpuLayout::constant_counts)).
    pub constant_counts: bool,
    /// `cast_rays` runs a thread per (lifter, ray), in workgroups of a factory's lifters
    /// ([`Grid::RayBlocks`], [`GpuLayout::ray_threads`](crate::gpu::GpuLayout::ray_threads)).
    pub ray_threads: bool,
    /// How `put_obs` writes: a store; with [`ObsStores::Skipped`] (timing only) an add of
    /// each observation element to a per-thread sum instead, which the thread stores once,
    /// at its own index of `obs`; with [`ObsStores::Staged`] a write into the workgroup's
    /// rows ([`Self::staged_obs_rows`]).
    pub obs_stores: ObsStores,
    /// With [`ObsStores::Staged`], observations staged in workgroup memory: a pass that
    /// writes them runs this many lifters a workgroup ([`Grid::ObsRows`]), `put_obs` writes
    /// into the workgroup's rows, and after a barrier the workgroup stores them together,
    /// consecutive threads consecutive words, instead of each thread its own row 4 ×
    /// `obs_len` bytes from the next one's. 0 otherwise.
    pub staged_obs_rows: u32,
    /// Loops over a factory's objects that call a [`SHARED_LOADS`] helper load each
    /// object once per subgroup and pass it between lanes by `subgroupShuffle`
    /// (`shaders/lib/shared_loads/`), rather than in every lane: on a device with
    /// `SUBGROUP`, unless [`GpuLayout::plain_loads`].
    ///
    /// [`SHARED_LOADS`]: super::table::SHARED_LOADS
    /// [`GpuLayout::plain_loads`]: crate::gpu::GpuLayout::plain_loads
    pub subgroup_loads: bool,
    /// Bit `a` set: scenario array `a` ([`SceneArray`] as `u32`) is bound as a uniform
    /// buffer of its words ([`crate::gpu::buffers::scene_accessor`]), not as storage. On
    /// lavapipe a word from a uniform buffer costs about a sixth of one from storage
    /// (docs/gpu.md, "The scene in uniform buffers");
    /// [`GpuLayout::scene_in_storage`](crate::gpu::GpuLayout::scene_in_storage) keeps them
    /// all in storage.
    pub uniform_scene: u32,
}

/// The `params` fields [`ArraySizes::constant_counts`] replaces, and their constants.
pub(super) const COUNTED: [(&str, &str); 3] = [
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
        obs_stores: ObsStores::Scattered,
        staged_obs_rows: 0,
        subgroup_loads: false,
        uniform_scene: 0,
    };

    /// The scenario's own sizes, in the default layout.
    pub fn of(s: &Scenario) -> ArraySizes {
        ArraySizes {
            lifters: s.params.lifters,
            rays: s.params.rays,
            neighbour_slots: s.params.neighbour_slots,
            ..ArraySizes::MAX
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

    pub(super) fn wgsl(&self) -> String {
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
    /// [`ObsStores::Skipped`] an add to the thread's `obs_sum`, which the entry point
    /// stores at the end, so that the compiler keeps all the work the observations need;
    /// with [`ObsStores::Staged`] a write into the workgroup's stage, which the entry
    /// point stores after its barrier.
    pub(super) fn put_obs(&self) -> String {
        if self.obs_stores == ObsStores::Skipped {
            "// put_obs (src/gpu/kernels.rs ArraySizes::skip_obs_stores): timing only, the sum of the\n\
             // observations is stored once per thread instead of each one.\n\
             var<private> obs_sum: f32;\n\
             fn put_obs(at: u32, v: f32) {\n    obs_sum += v;\n}\n"
                .to_string()
        } else if self.obs_stores == ObsStores::Staged {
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
    pub(super) fn counted(&self, wgsl: &str) -> String {
        if !self.constant_counts {
            return wgsl.to_string();
        }
        COUNTED.iter().fold(wgsl.to_string(), |out, (field, constant)| replace_whole(&out, field, constant))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::kernels::KERNELS;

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
}
