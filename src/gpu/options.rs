//! How a [`GpuVecEnv`](super::GpuVecEnv) is built ([`GpuOptions`]) and how its kernels are
//! laid out ([`GpuLayout`]). Each layout option is declared once, here: a field of
//! [`GpuLayout`] and its rows in [`LAYOUT_CHOICES`], from which `lifters bench` makes its
//! flags, `benches/gpu-check.sh` its modes (`lifters bench --list-gpu-layouts`) and the
//! kernel tests their comparisons with the CPU.

/// Construction options.
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// At most this many factories per chunk (the adapter's limits decide otherwise);
    /// tests use it to exercise chunking at small sizes.
    pub max_chunk_factories: Option<usize>,
    /// At most this many workgroups per dispatch dimension (the adapter's limit
    /// otherwise); tests use it to exercise two-dimensional dispatches at small sizes.
    pub max_workgroups_per_dimension: Option<u32>,
    /// At most this many storage buffers in a fused pass (the adapter's limit otherwise);
    /// tests use it to run the partial fusions that a device with fewer gets.
    pub max_fused_storage_buffers: Option<u32>,
    /// How the kernels are compiled and dispatched.
    pub layout: GpuLayout,
}

impl From<GpuLayout> for GpuOptions {
    fn from(layout: GpuLayout) -> Self {
        GpuOptions { layout, ..Default::default() }
    }
}

/// How the kernels are compiled and dispatched: the default in every field, unless a GPU
/// check is to measure another. [`LAYOUT_CHOICES`] describes every value but the defaults.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct GpuLayout {
    /// Compile the kernels' loops over lifters, rays and neighbour slots to the scenario's
    /// counts as constants ([`ArraySizes::constant_counts`]), so that a driver may unroll
    /// them. Off by default: on lavapipe it made `cast_rays` slower (docs/gpu.md), and on
    /// a GPU it is not yet measured (`benches/gpu-check.sh` times both).
    ///
    /// [`ArraySizes::constant_counts`]: super::kernels::ArraySizes::constant_counts
    pub constant_counts: bool,
    /// Run `cast_rays` with a thread per (lifter, ray) and the factory's bricks staged in
    /// workgroup memory ([`ArraySizes::ray_threads`], `shaders/variants/cast_rays_per_ray.wgsl`),
    /// instead of a thread per lifter. Off by default: it is the layout for GPUs, where
    /// lanes of one lifter share their reads; on lavapipe it is slower (docs/gpu.md), and
    /// on a GPU it is not yet measured (`benches/gpu-check.sh` times both).
    ///
    /// [`ArraySizes::ray_threads`]: super::kernels::ArraySizes::ray_threads
    pub ray_threads: bool,
    /// Run every kernel as a dispatch of its own, so that the per-kernel split
    /// ([`KernelProfiler`]) times each rule. By default consecutive kernels that the
    /// same threads may run one after another are fused into one dispatch
    /// ([`plan_passes`]): `resolve_picks` and `drop_bricks`; `apply_faults`,
    /// `advance_clock` and `reset_factories`; and `observe`, `cast_rays` and
    /// `mask_moves`, 43 dispatches a decision of paper-6 instead of 60.
    ///
    /// [`KernelProfiler`]: super::KernelProfiler
    /// [`plan_passes`]: super::kernels::plan_passes
    pub unfused: bool,
    /// How each observation element reaches memory.
    pub obs_stores: ObsStores,
    /// Load every object in every lane, as on a device without `SUBGROUP`, instead of
    /// once per subgroup and passed between lanes by shuffles
    /// ([`ArraySizes::subgroup_loads`], `shaders/lib/shared_loads/`). By default the
    /// loads are shared wherever the device has subgroups: on lavapipe, where every word a
    /// lane loads costs a loop over its lanes, `assign_owners` then takes about 40 % of
    /// its time and `advance_humans` 70 % (docs/gpu.md). On a GPU it is not yet measured
    /// (`benches/gpu-check.sh` times both).
    ///
    /// [`ArraySizes::subgroup_loads`]: super::kernels::ArraySizes::subgroup_loads
    pub plain_loads: bool,
    /// Bind every scenario array as a storage buffer. By default each one that fits
    /// [`UNIFORM_SCENE_BYTES`] is a uniform buffer of its words
    /// ([`ArraySizes::uniform_scene`]) where the device has room for them: they are small,
    /// read-only and the same for every factory, what uniform buffers are for, and on
    /// lavapipe a uniform word costs about a sixth of a storage word (docs/gpu.md). On a
    /// GPU, where lanes reading different words of a uniform buffer may be served one
    /// address at a time, it is not yet measured (`benches/gpu-check.sh` times both).
    ///
    /// [`UNIFORM_SCENE_BYTES`]: super::buffers::UNIFORM_SCENE_BYTES
    /// [`ArraySizes::uniform_scene`]: super::kernels::ArraySizes::uniform_scene
    pub scene_in_storage: bool,
}

/// How the kernels' observation elements reach memory (`put_obs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ObsStores {
    /// Each thread stores its own row, 4 × `obs_len` bytes from the next lane's.
    #[default]
    Scattered,
    /// Timing only, the observations wrong: every observation element is added to its
    /// thread's sum instead of stored, and the sum stored once per thread, so that a GPU
    /// check measures what the scattered stores cost (189 per lifter of paper-6, 628 bytes
    /// apart between lanes), and so whether coalescing them would pay. Needs every
    /// observation written in one pass: the default `cast_rays`, fused with `observe`.
    Skipped,
    /// Stage each workgroup's observation rows in workgroup memory and store them
    /// together, consecutive threads consecutive words ([`ArraySizes::staged_obs_rows`]),
    /// instead of each thread its own row, 4 × `obs_len` bytes from the next lane's, so
    /// that a warp's stores coalesce. The workgroups of that pass hold as many lifters as
    /// the device's workgroup memory has rows for, in whole warps of 32 where it has room
    /// for one, at most [`WORKGROUP`]: 32 on lavapipe (32 KB), 64 where 48 KB. Off by
    /// default: on lavapipe workgroup memory is ordinary memory and staging only adds a
    /// copy (docs/gpu.md); on a GPU it is not yet measured (`benches/gpu-check.sh` times
    /// both). Needs every observation written in one pass, as [`Self::Skipped`] does.
    ///
    /// [`ArraySizes::staged_obs_rows`]: super::kernels::ArraySizes::staged_obs_rows
    /// [`WORKGROUP`]: super::kernels::WORKGROUP
    Staged,
}

/// A value of a [`GpuLayout`] option other than its default, and how a tool selects it.
#[derive(Clone, Copy, Debug)]
pub struct LayoutChoice {
    /// The option: its field of [`GpuLayout`], in kebab-case.
    pub option: &'static str,
    /// The value, in kebab-case: `on` for a switch. The choices of one option exclude each
    /// other.
    pub value: &'static str,
    /// The word of the flag that selects it (`lifters bench --<flag>`), also the name of its
    /// mode in `benches/gpu-check.sh`.
    pub flag: &'static str,
    /// What it changes, in a line (the flag's help).
    pub doc: &'static str,
    /// The same in a few words, for the header of a table.
    pub says: &'static str,
    /// The kernel it changes most, whose pass time a GPU check sets beside the default's.
    pub watch: &'static str,
    /// Timing only: the observations it computes are not the CPU's, so a comparison with
    /// the CPU leaves them out.
    pub timing_only: bool,
    pub set: fn(&mut GpuLayout),
    pub is_set: fn(&GpuLayout) -> bool,
}

/// The rows of [`LAYOUT_CHOICES`], each under its flag's help as a doc comment: how the
/// choice sets its field of [`GpuLayout`], `field = value;`, then the option and value,
/// the flag's word, the kernel it changes most and the header's words, and last
/// `timing only` where the observations it computes are wrong.
macro_rules! layout_choices {
    ($($(#[doc = $help:literal])+ $field:ident = $set:expr;
       $option:literal = $value:literal, $flag:literal, $watch:literal, $says:literal $($timing:ident $only:ident)?;)*) => {
        [$(LayoutChoice {
            option: $option,
            value: $value,
            flag: $flag,
            doc: concat!($($help),+).trim_ascii_start(),
            says: $says,
            watch: $watch,
            timing_only: layout_choices!(@timing $($timing $only)?),
            set: |l| l.$field = $set,
            is_set: |l| l.$field == $set,
        }),*]
    };
    (@timing) => { false };
    (@timing timing only) => { true };
}

/// Every layout choice, in the order of the flags of `lifters bench` (and of its JSON).
pub const LAYOUT_CHOICES: &[LayoutChoice] = &layout_choices![
    /// the kernels' loops over lifters, rays and neighbour slots compiled to the scenario's counts as
    /// constants
    constant_counts = true;
    "constant-counts" = "on", "constant-counts", "cast_rays", "loops to constant counts";
    /// `cast_rays` with a thread per (lifter, ray) and the factory's bricks staged in workgroup memory
    ray_threads = true;
    "ray-threads" = "on", "ray-threads", "cast_rays", "a thread per ray";
    /// every kernel a dispatch of its own, none fused, so that the split times each rule
    unfused = true;
    "unfused" = "on", "unfused", "cast_rays", "every kernel a dispatch of its own";
    /// each lifter's observation summed, not stored, so that the difference from the default is what
    /// its scattered stores cost
    obs_stores = ObsStores::Skipped;
    "obs-stores" = "skipped", "skip-obs-stores", "cast_rays", "observation stores skipped (timing only)" timing only;
    /// each workgroup's observation rows staged in workgroup memory and stored together, so that a
    /// warp's stores coalesce
    obs_stores = ObsStores::Staged;
    "obs-stores" = "staged", "stage-obs-stores", "cast_rays", "observation stores staged";
    /// every lane loads every object itself, as on a device without subgroups, instead of the loads a
    /// subgroup's lanes share
    plain_loads = true;
    "plain-loads" = "on", "plain-loads", "assign_owners", "loads in every lane";
    /// every scenario array in a storage buffer, instead of the uniform buffers that hold those that fit
    scene_in_storage = true;
    "scene-in-storage" = "on", "scene-storage", "resolve_moves", "the scene in storage buffers";
];

impl GpuLayout {
    /// The default layout with `choice` made.
    pub fn with(choice: &LayoutChoice) -> GpuLayout {
        let mut layout = GpuLayout::default();
        (choice.set)(&mut layout);
        layout
    }

    /// The choices this layout makes, in [`LAYOUT_CHOICES`]' order.
    pub fn choices(&self) -> impl Iterator<Item = &'static LayoutChoice> + '_ {
        LAYOUT_CHOICES.iter().filter(|c| (c.is_set)(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    /// Each choice makes itself and no other, the default makes none, the choices of one
    /// option replace each other, and the words that name them are kebab-case and unique.
    #[test]
    fn every_choice_is_set_alone_and_named_once() {
        assert_eq!(GpuLayout::default().choices().count(), 0);
        let mut layouts = HashSet::from([GpuLayout::default()]);
        for c in LAYOUT_CHOICES {
            let made: Vec<&str> = GpuLayout::with(c).choices().map(|m| m.flag).collect();
            assert_eq!(made, [c.flag], "{c:?}");
            assert!(layouts.insert(GpuLayout::with(c)), "{}: the layout of another choice", c.flag);
            for other in LAYOUT_CHOICES.iter().filter(|o| o.option == c.option) {
                let mut both = GpuLayout::with(other);
                (c.set)(&mut both);
                assert_eq!(
                    both.choices().map(|m| m.flag).collect::<Vec<_>>(),
                    [c.flag],
                    "{} then {}",
                    other.flag,
                    c.flag
                );
            }
            for word in [c.option, c.value, c.flag] {
                assert!(
                    !word.is_empty()
                        && word.split('-').all(|w| !w.is_empty() && w.chars().all(|x| x.is_ascii_lowercase())),
                    "{word:?} is not kebab-case"
                );
            }
        }
        let flags: HashSet<&str> = LAYOUT_CHOICES.iter().map(|c| c.flag).collect();
        let values: HashSet<(&str, &str)> = LAYOUT_CHOICES.iter().map(|c| (c.option, c.value)).collect();
        assert_eq!((flags.len(), values.len()), (LAYOUT_CHOICES.len(), LAYOUT_CHOICES.len()));
        assert!(
            LAYOUT_CHOICES.iter().all(|c| crate::sim::rules::rule(c.watch).is_some()),
            "a watched kernel is no rule"
        );
    }
}
