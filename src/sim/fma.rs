//! How the float rules' multiply-adds round, so that a test can measure what a GPU
//! driver's FMA contraction could change.
//!
//! naga emits no no-contraction decoration, so a Vulkan driver may fuse any `a * b + c` in
//! a shader into one rounding (NVIDIA's do); llvmpipe and rustc never fuse. Writing the
//! sums as WGSL `fma()` does not pin the rounding either: SPIR-V lets a driver lower `Fma`
//! unfused, and lavapipe does (tried: the paper-6 CPU-vs-GPU rollout then failed at
//! decision 200 on a near-tangent ray, fraction 0.56956 against 0.56954).
//!
//! So the rules leave contraction nothing that matters:
//! - **Rays** (`cast_rays`) have no multiply-add left: boxes and walls are `(a − b) · c`,
//!   circles are hit and measured in integers, and the angular cull is conservative. A
//!   driver's rounding cannot change a tag or a distance.
//! - **Cells** (`assign_partitions`): which lifters are neighbours is decided in
//!   integers. The cell polygon, which only feeds the observation's centroid and area, is
//!   clipped in f32 with [`MulAdd::mad`] and [`MulAdd::dot2`], generic over the rounding:
//!   the simulator runs it [`Unfused`], bit for bit what llvmpipe computes, and
//!   `tests::contraction_moves_a_cell_only_by_rounding` runs it [`Fused`] and
//!   [`FusedSecond`] too. Clipping is continuous in its inputs, so a flipped near-zero
//!   side test moves a vertex by rounding only, and the test shows the outputs within the
//!   kernel tests' tolerance.

/// How a multiply-add `a * b + c`, and a sum of two products `a * b + c * d`, round.
pub trait MulAdd {
    fn mad(a: f32, b: f32, c: f32) -> f32;
    fn dot2(a: f32, b: f32, c: f32, d: f32) -> f32;
}

/// Every product and sum rounded, as compiled without contraction: what both paths
/// compute.
pub struct Unfused;

/// One rounding for a multiply-add (`f32::mul_add`), and a sum of two products with the
/// first one fused into the sum: what a contracting driver may compute.
pub struct Fused;

/// As [`Fused`], but a sum of two products with the second one fused: a driver may pick
/// either.
pub struct FusedSecond;

impl MulAdd for Unfused {
    #[inline(always)]
    fn mad(a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
    #[inline(always)]
    fn dot2(a: f32, b: f32, c: f32, d: f32) -> f32 {
        a * b + c * d
    }
}

impl MulAdd for Fused {
    #[inline(always)]
    fn mad(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn dot2(a: f32, b: f32, c: f32, d: f32) -> f32 {
        a.mul_add(b, c * d)
    }
}

impl MulAdd for FusedSecond {
    #[inline(always)]
    fn mad(a: f32, b: f32, c: f32) -> f32 {
        Fused::mad(a, b, c)
    }
    #[inline(always)]
    fn dot2(a: f32, b: f32, c: f32, d: f32) -> f32 {
        c.mul_add(d, a * b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::rules::assign_partitions::cell_stats_rounded;
    use crate::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};

    fn close(a: f32, b: f32, tolerance: f32) -> bool {
        (a - b).abs() <= tolerance * a.abs().max(b.abs()).max(1.0)
    }

    /// Cell clipping evaluated as the simulator does (unfused) and as a contracting driver
    /// may (fused, with either product of a sum of two fused), on random-action states of
    /// three scenarios: the centroid and area agree to 1e-5 of their size (the kernel
    /// tests' tolerance), so contraction moves them only by rounding. How many values differ
    /// in their bits is printed.
    #[test]
    fn contraction_moves_a_cell_only_by_rounding() {
        let (mut cells, mut first_bits, mut second_bits) = (0, 0, 0);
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
                    for i in 0..d.lifters {
                        let at = format!("{name} step {t} factory {f} lifter {i}");
                        let b = cell_stats_rounded::<Unfused>(&s.params, pos, health, i);
                        for (kind, a, bits) in [
                            ("fused", cell_stats_rounded::<Fused>(&s.params, pos, health, i), &mut first_bits),
                            (
                                "fused second",
                                cell_stats_rounded::<FusedSecond>(&s.params, pos, health, i),
                                &mut second_bits,
                            ),
                        ] {
                            for (field, x, y) in [("cx", a.cx, b.cx), ("cy", a.cy, b.cy), ("area", a.area, b.area)] {
                                assert!(close(x, y, 1e-5), "{at} cell {field}: {kind} {x} vs unfused {y}");
                                *bits += (x.to_bits() != y.to_bits()) as usize;
                            }
                        }
                        cells += 1;
                    }
                }
            }
        }
        println!("of {} cell values, {first_bits} differ in bits fused, {second_bits} fused second", 3 * cells);
        assert!(cells > 500, "only {cells} cells compared");
        assert!(first_bits > 0 && second_bits > 0, "no cell value differs fused one way: the test compares nothing");
    }
}
