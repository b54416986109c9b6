//! The kernel table: a [`Kernel`] per rule of [`crate::sim::rules`], with its shader, its
//! threads and its bindings; the other layouts of a rule's shader; and the helper files a
//! kernel includes when it calls them.

use super::scan::calls;
use super::sizes::{ArraySizes, Grid};
use crate::sim::rules::{self, Binding, Threads};

/// `shaders/lib/common.wgsl`, the helpers every kernel includes (public for helper tests).
pub const COMMON: &str = include_str!("../../../shaders/lib/common.wgsl");

/// Helpers that use bindings: (function name, source). A kernel includes each it calls.
pub(super) const HELPERS: &[(&str, &str)] = &[
    ("group_within", include_str!("../../../shaders/lib/group_within.wgsl")),
    ("nearest_active", include_str!("../../../shaders/lib/nearest_active.wgsl")),
    ("ray_box", include_str!("../../../shaders/lib/rays.wgsl")),
    ("solid_rect", include_str!("../../../shaders/lib/solid_rect.wgsl")),
];

/// Helpers whose loads a subgroup's lanes share ([`ArraySizes::subgroup_loads`]): each
/// function, the file that shares them by subgroup shuffles (`shaders/lib/shared_loads/`,
/// which all call [`SHARE`]) and the one that loads in every lane instead
/// (`shaders/lib/plain_loads/`). A kernel that calls one needs every lane of a subgroup
/// running, so its pass gets the entry point of [`Kernel::shares_loads`].
pub(super) const SHARED_LOADS: &[(&str, &str, &str)] = &[
    (
        "nearest_active_shared",
        include_str!("../../../shaders/lib/shared_loads/nearest_active.wgsl"),
        include_str!("../../../shaders/lib/plain_loads/nearest_active.wgsl"),
    ),
    (
        "lifter_newly_hit_shared",
        include_str!("../../../shaders/lib/shared_loads/lifter_newly_hit.wgsl"),
        include_str!("../../../shaders/lib/plain_loads/lifter_newly_hit.wgsl"),
    ),
    (
        "near_groups_shared",
        include_str!("../../../shaders/lib/shared_loads/near_groups.wgsl"),
        include_str!("../../../shaders/lib/plain_loads/near_groups.wgsl"),
    ),
    (
        "machine_newly_hit_shared",
        include_str!("../../../shaders/lib/shared_loads/machine_newly_hit.wgsl"),
        include_str!("../../../shaders/lib/plain_loads/machine_newly_hit.wgsl"),
    ),
];

/// Which lanes load and hold what: the part of the shared loads every function uses (public
/// for the kernel test that checks it on its own, subgroups full and not).
pub const SHARE: (&str, &str) = ("share", include_str!("../../../shaders/lib/shared_loads/share.wgsl"));

/// Another layout of a rule's kernel, with its own shader in `shaders/variants/`.
pub(super) struct Variant {
    pub(super) rule: &'static str,
    /// Within `shaders/`.
    pub(super) file: &'static str,
    pub(super) source: &'static str,
}

/// `cast_rays` laid out with a thread per (lifter, ray) ([`ArraySizes::ray_threads`]).
pub(super) const PER_RAY: Variant = Variant {
    rule: "cast_rays",
    file: "variants/cast_rays_per_ray.wgsl",
    source: include_str!("../../../shaders/variants/cast_rays_per_ray.wgsl"),
};

/// One compute kernel: a rule and its shader.
pub struct Kernel {
    pub name: &'static str,
    pub(super) source: &'static str,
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
            source: include_str!(concat!("../../../shaders/", stringify!($name), ".wgsl")),
            threads: rules::$name::SPEC.threads,
            bindings: rules::$name::SPEC.bindings,
        }),*];
    };
}
crate::with_rules!(kernel_list);

pub fn kernel(name: &str) -> Option<&'static Kernel> {
    KERNELS.iter().find(|k| k.name == name)
}

impl Kernel {
    /// The shader this kernel is compiled from with `sizes`: its rule's file, or for
    /// `cast_rays` with [`ArraySizes::ray_threads`] the per-ray layout.
    pub(super) fn source(&self, sizes: &ArraySizes) -> (String, &'static str) {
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
}

/// A kernel named `try_rule` of `source` that binds nothing of its own, for the composer's tests.
#[cfg(test)]
pub(super) fn kernel_with(source: &'static str, threads: Threads) -> Kernel {
    Kernel { name: "try_rule", source, threads, bindings: &[] }
}

#[cfg(test)]
mod tests {
    use super::PER_RAY;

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

    /// `shaders/variants/` holds the other layouts of a rule's kernel that `kernels/table.rs`
    /// compiles, and nothing else, each named after its rule.
    #[test]
    fn every_variant_file_is_compiled() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/variants");
        let files: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| format!("variants/{}", e.unwrap().file_name().to_string_lossy()))
            .collect();
        assert_eq!(files, [PER_RAY.file], "files in shaders/variants/");
        assert!(PER_RAY.file.starts_with(&format!("variants/{}_", PER_RAY.rule)));
        assert!(crate::sim::rules::rule(PER_RAY.rule).is_some());
    }
}
