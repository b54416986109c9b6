//! The generated WGSL declarations against the Rust layouts, as naga sees them.

use lifters::gpu::ObsStores;
use lifters::gpu::kernels::{ArraySizes, KERNELS, Kernel, Pass, plan_passes};
use lifters::gpu::prelude::{scalar, wgsl_ident, wgsl_prelude};
use lifters::sim::layout::structs;
use wgpu::naga::common::wgsl::TypeContext;

/// Parses `source` and checks every shared struct's member offsets, types and size
/// against `structs()`.
pub fn check_layouts(source: &str) -> Result<(), String> {
    let module = wgpu::naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    let mut layouter = wgpu::naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).map_err(|e| format!("layout: {e}"))?;
    for st in structs() {
        let (name, fields, size) = (st.name, st.fields, st.size);
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .ok_or_else(|| format!("struct {name} is missing from the WGSL"))?;
        let wgpu::naga::TypeInner::Struct { members, span } = &ty.inner else {
            return Err(format!("{name} is not a struct in WGSL"));
        };
        if *span as usize != size || layouter[handle].size as usize != size {
            return Err(format!("{name}: WGSL size {span}, Rust size {size}"));
        }
        if members.len() != fields.len() {
            return Err(format!("{name}: WGSL has {} members, Rust {}", members.len(), fields.len()));
        }
        for (m, (field, ty, offset)) in members.iter().zip(&fields) {
            let wgsl_ty = scalar(*ty);
            let want = wgsl_ident(field);
            if m.name.as_deref() != Some(want.as_str()) {
                return Err(format!("{name}: WGSL member {:?} where Rust has `{field}`", m.name));
            }
            if m.offset as usize != *offset {
                return Err(format!("{name}.{field}: WGSL offset {}, Rust offset {offset}", m.offset));
            }
            let got = module.to_ctx().type_to_string(m.ty);
            if got.replace(' ', "") != wgsl_ty.replace(' ', "") {
                return Err(format!("{name}.{field}: WGSL type {got}, Rust type {wgsl_ty}"));
            }
        }
    }
    Ok(())
}

#[test]
fn prelude_matches_rust_layouts() {
    check_layouts(&wgsl_prelude()).unwrap();
}

/// Every kernel's composed source, and every fused pass that a plan of one step makes
/// under some storage limit (the whole fusions, and the parts a device of fewer storage
/// buffers gets), at the largest array sizes and at the smallest scenario's, with its
/// loops to `params`' counts and to constant ones, and with `cast_rays` a thread per ray
/// (at the largest sizes, 4 lifters of 64 rays a workgroup), and with the observation
/// stores skipped (`ObsStores::Skipped`) and staged (`ObsStores::Staged`, at the largest sizes and
/// at the smallest scenario's with constant counts), parses, validates, and
/// declares the shared structs exactly as Rust lays them out; needs no adapter.
#[test]
fn every_kernel_composes_and_validates() {
    let one = lifters::sim::scenario::load("paper-1", 0).unwrap();
    let counted = ArraySizes { constant_counts: true, ..ArraySizes::of(&one) };
    let per_ray = ArraySizes { ray_threads: true, ..ArraySizes::MAX };
    let no_stores = ArraySizes { obs_stores: ObsStores::Skipped, ..ArraySizes::MAX };
    let staged = ArraySizes { obs_stores: ObsStores::Staged, staged_obs_rows: 6, ..ArraySizes::MAX };
    let staged_counted = ArraySizes { obs_stores: ObsStores::Staged, staged_obs_rows: 32, ..counted };
    let shared = ArraySizes { subgroup_loads: true, ..ArraySizes::MAX };
    let shared_counted = ArraySizes { subgroup_loads: true, ..counted };
    let uniform_scene = ArraySizes { uniform_scene: u32::MAX, ..shared };
    let uniform_per_ray = ArraySizes { uniform_scene: u32::MAX, ..per_ray };
    let kernels: Vec<&Kernel> = KERNELS.iter().collect();
    let mut fused = std::collections::BTreeSet::new();
    for sizes in [
        ArraySizes::MAX,
        ArraySizes::of(&one),
        counted,
        per_ray,
        no_stores,
        staged,
        staged_counted,
        shared,
        shared_counted,
        uniform_scene,
        uniform_per_ray,
    ] {
        let singles = kernels.iter().map(|&k| Pass::single(k));
        let mut fused_passes: Vec<Pass> = vec![];
        for max in [u32::MAX, 20, 17, 16, 14, 13, 12] {
            for pass in plan_passes(&kernels, &sizes, max) {
                if pass.kernels.len() > 1 && !fused_passes.iter().any(|p| p.name() == pass.name()) {
                    fused.insert(pass.name());
                    fused_passes.push(pass);
                }
            }
        }
        for pass in singles.chain(fused_passes) {
            let name = pass.name();
            let src = pass.compose(&sizes).unwrap_or_else(|e| panic!("{e:#}"));
            check_layouts(&src).unwrap_or_else(|e| panic!("kernel {name}: {e}"));
            let module = wgpu::naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("kernel {name}: {}", e.emit_to_string(&src)));
            // Only the shared loads may use subgroups: without them the kernels compile for
            // a device that has none.
            let capabilities = if sizes.subgroup_loads {
                wgpu::naga::valid::Capabilities::SUBGROUP
            } else {
                wgpu::naga::valid::Capabilities::empty()
            };
            wgpu::naga::valid::Validator::new(wgpu::naga::valid::ValidationFlags::all(), capabilities)
                .validate(&module)
                .unwrap_or_else(|e| panic!("kernel {name}: {}", e.emit_to_string(&src)));
            assert!(
                module.entry_points.iter().any(|e| e.name == pass.entry()),
                "kernel {name} has no entry point named {}",
                pass.entry()
            );
        }
    }
    for name in [
        "apply_faults+advance_clock+reset_factories",
        "apply_faults+advance_clock",
        "observe+cast_rays+mask_moves",
        "observe+cast_rays",
        "resolve_picks+drop_bricks",
    ] {
        assert!(fused.contains(name), "{name} is not among the fused passes checked: {fused:?}");
    }
}
