//! How the float rules' multiply-adds round, so that a test can measure what a GPU
//! driver's FMA contraction could change.
//!
//! naga emits no no-contraction decoration, so a Vulkan driver may fuse any `a * b + c` in
//! a shader into one rounding (NVIDIA's do); llvmpipe and rustc never fuse. The float rules
//! whose results feed comparisons or outputs — a ray's hit distance (`cast_rays`), a
//! partition cell's vertices (`assign_partitions`) — spell each multiply-add as
//! [`MulAdd::mad`] and are generic over the rounding: the simulator runs them [`Unfused`],
//! bit for bit what the shaders compute on llvmpipe, and
//! `tests::contraction_changes_no_ray_tag_or_cell` runs them [`Fused`] too.
//!
//! Writing the sums as WGSL `fma()` does not make the two paths agree: SPIR-V lets a
//! driver lower `Fma` unfused, and lavapipe does. Tried with `fma()` in the shader's
//! `ray_circle` and `f32::mul_add` in the twin, the paper-6 CPU-vs-GPU rollout failed at
//! decision 200 (a near-tangent ray's fraction 0.56956 vs 0.56954); with the twin unfused
//! it passed. Immunity needs the hit tests in integers (issue 11); until then the test
//! bounds what contraction can do.

/// How a multiply-add `a * b + c` rounds.
pub trait MulAdd {
    fn mad(a: f32, b: f32, c: f32) -> f32;
}

/// Two roundings, as `a * b + c` compiled without contraction: what both paths compute.
pub struct Unfused;

/// One rounding (`f32::mul_add`): what a contracting driver may compute.
pub struct Fused;

impl MulAdd for Unfused {
    #[inline(always)]
    fn mad(a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
}

impl MulAdd for Fused {
    #[inline(always)]
    fn mad(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::consts::{BRICK_ON_FLOOR, MAX_RAYS, NO_HIT};
    use crate::sim::layout::Vec2i;
    use crate::sim::rules::assign_partitions::cell_stats_rounded;
    use crate::sim::rules::cast_rays::{RayHits, cast_all_rounded};
    use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};

    fn close(a: f32, b: f32, tolerance: f32) -> bool {
        (a - b).abs() <= tolerance * a.abs().max(b.abs()).max(1.0)
    }

    /// The float rules evaluated as the simulator does (unfused) and as a contracting
    /// driver may (fused): on random-action states of three scenarios no ray's tag
    /// changes and the distances and cells agree to 1e-5 of their size (the kernel tests'
    /// tolerance), so contraction moves these outputs only by rounding. How many values
    /// differ in their bits is printed. A near-tangent ray can still move by more (one did
    /// in a 300-decision rollout, see the module's note), which is why this bounds and
    /// does not prove.
    #[test]
    fn contraction_changes_no_ray_tag_or_cell() {
        let (mut rays, mut ray_bits, mut cells, mut cell_bits) = (0, 0, 0, 0);
        for name in ["paper-6", "random-8", "factory-16"] {
            let s = crate::sim::scenario::load(name, 11).unwrap();
            let factories = 4;
            let mut env = CpuVecEnv::new(&s, factories).unwrap();
            let mut actions = vec![0u32; factories * s.lifters()];
            for t in 0..150 {
                random_actions(&s, factories, t, &mut actions);
                env.step(Actions::Discrete(&actions)).unwrap();
                if t % 10 != 9 {
                    continue;
                }
                let w = env.world().unwrap();
                let d = w.dims;
                for f in 0..d.factories {
                    let pos = &w.pos[f * d.lifters..(f + 1) * d.lifters];
                    let health = &w.health[f * d.lifters..(f + 1) * d.lifters];
                    let humans = &w.human_pos[f * d.humans..(f + 1) * d.humans];
                    let shuttle = &w.shuttle[f * d.machines..(f + 1) * d.machines];
                    let floor: Vec<Vec2i> = w.bricks[f * d.bricks..(f + 1) * d.bricks]
                        .iter()
                        .filter(|b| b.holder == BRICK_ON_FLOOR)
                        .map(|b| Vec2i { x: b.x, y: b.y })
                        .collect();
                    for i in 0..d.lifters {
                        let at = format!("{name} step {t} factory {f} lifter {i}");
                        let blank = || RayHits { dist: [0.0; MAX_RAYS as usize], tag: [NO_HIT; MAX_RAYS as usize] };
                        let (mut fused, mut unfused) = (blank(), blank());
                        cast_all_rounded::<Fused>(&s, pos, humans, shuttle, &floor, i, &mut fused);
                        cast_all_rounded::<Unfused>(&s, pos, humans, shuttle, &floor, i, &mut unfused);
                        for k in 0..s.ray_dirs.len() {
                            let (a, b) = (fused.dist[k], unfused.dist[k]);
                            assert_eq!(fused.tag[k], unfused.tag[k], "{at} ray {k}: tag fused vs unfused ({a} vs {b})");
                            assert!(close(a, b, 1e-5), "{at} ray {k}: distance fused {a} vs unfused {b}");
                            rays += 1;
                            ray_bits += (a.to_bits() != b.to_bits()) as usize;
                        }
                        let (a, b) = (
                            cell_stats_rounded::<Fused>(&s.params, pos, health, i),
                            cell_stats_rounded::<Unfused>(&s.params, pos, health, i),
                        );
                        for (field, x, y) in [("cx", a.cx, b.cx), ("cy", a.cy, b.cy), ("area", a.area, b.area)] {
                            assert!(close(x, y, 1e-5), "{at} cell {field}: fused {x} vs unfused {y}");
                            cell_bits += (x.to_bits() != y.to_bits()) as usize;
                        }
                        cells += 1;
                    }
                }
            }
        }
        println!(
            "fused vs unfused: {ray_bits} of {rays} ray distances and {cell_bits} of {} cell values differ in bits",
            3 * cells
        );
        assert!(rays > 10_000 && cells > 500, "only {rays} rays and {cells} cells compared");
    }
}
