//! Swish (SiLU, x·σ(x)), ML-Agents' activation, as one backend extension op.
//!
//! Why not `burn::tensor::activation::silu`: on burn-flex it is `x * sigmoid(x)` with a
//! scalar libm `expf` per element on one thread, and burn's autodiff recomputes the sigmoid
//! in the backward pass. A `perf record` of PPO on paper-6 × 64 factories put 39 % of all
//! CPU time in `expf` and flex's unary loop. Here the CPU forward computes σ once with a
//! polynomial `exp` the compiler vectorises, keeps σ for the backward pass, and the
//! backward is plain multiply-adds. Other backends (wgpu, ndarray) run the same maths
//! composed from their own ops.
//!
//! GAIL's gradient penalty differentiates a closed-form input gradient, which holds each
//! layer's slope swish′ as well: [`swish_slope`] is a second op with its own closed-form
//! backward (swish″), so that path has no composed sigmoid either.

// ndarray is deprecated upstream, but `lifters bench-nn` still measures it against flex,
// so the op must route there too.
#![allow(deprecated)]

use burn::backend::NdArray;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Dispatch, Flex, backend_extension};
use burn::prelude::*;
use burn::tensor::{DType, TensorData};

#[backend_extension(Flex, NdArray, Cube, Autodiff)]
pub trait SwishBackend: Backend {
    /// (x·σ(x), σ(x)).
    fn swish_and_sigmoid(x: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        composed::<Self>(x)
    }

    /// x·σ(x).
    fn swish(x: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::swish_and_sigmoid(x).0
    }

    /// The input gradient from the output y = x·σ(x), σ and the output gradient:
    /// d/dx x·σ(x) = σ + x·σ·(1 − σ) = σ + y·(1 − σ).
    fn swish_backward(y: FloatTensor<Self>, s: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        let one_minus_s = Self::float_add_scalar(Self::float_neg(s.clone()), 1.0.into());
        let slope = Self::float_add(s, Self::float_mul(y, one_minus_s));
        Self::float_mul(grad, slope)
    }

    /// (swish′(x) = σ + x·σ·(1 − σ), σ(x)): GAIL's closed-form input gradient needs the
    /// slope of every Swish layer; σ is kept for the backward pass.
    fn swish_slope_and_sigmoid(x: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        composed_slope::<Self>(x)
    }

    /// swish′(x), differentiable where autodiff is on (its own backward below).
    fn swish_slope(x: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::swish_slope_and_sigmoid(x).0
    }

    /// The input gradient of swish′ from x, σ and the output gradient:
    /// swish″(x) = σ·(1 − σ)·(2 + x·(1 − 2σ)).
    fn swish_slope_backward(x: FloatTensor<Self>, s: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        composed_slope_backward::<Self>(x, s, grad)
    }
}

/// Swish from the backend's own sigmoid and multiply.
fn composed<B: Backend>(x: FloatTensor<B>) -> (FloatTensor<B>, FloatTensor<B>) {
    let s = B::sigmoid(x.clone());
    (B::float_mul(x, s.clone()), s)
}

/// The values of an f32 tensor's data.
fn f32s(d: &TensorData) -> &[f32] {
    d.as_slice::<f32>().expect("an f32 tensor has f32 data")
}

/// (swish′, σ) from the backend's own ops.
fn composed_slope<B: Backend>(x: FloatTensor<B>) -> (FloatTensor<B>, FloatTensor<B>) {
    let (y, s) = composed::<B>(x);
    let one_minus_s = B::float_add_scalar(B::float_neg(s.clone()), 1.0.into());
    (B::float_add(s.clone(), B::float_mul(y, one_minus_s)), s)
}

/// grad · swish″(x) = grad · σ(1 − σ)(2 + x(1 − 2σ)) from the backend's own ops.
fn composed_slope_backward<B: Backend>(x: FloatTensor<B>, s: FloatTensor<B>, grad: FloatTensor<B>) -> FloatTensor<B> {
    let one_minus_s = B::float_add_scalar(B::float_neg(s.clone()), 1.0.into());
    let one_minus_2s = B::float_add_scalar(B::float_mul_scalar(s.clone(), (-2.0).into()), 1.0.into());
    let curve = B::float_add_scalar(B::float_mul(x, one_minus_2s), 2.0.into());
    B::float_mul(grad, B::float_mul(B::float_mul(s, one_minus_s), curve))
}

impl SwishBackend for NdArray {}
impl SwishBackend for burn::backend::Cube {}

impl SwishBackend for Flex {
    fn swish_and_sigmoid(x: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if x.dtype() != DType::F32 {
            return composed::<Self>(x);
        }
        let data = x.into_data();
        let shape = data.shape().clone();
        let input = f32s(&data);
        let mut y = vec![0f32; input.len()];
        let mut s = vec![0f32; input.len()];
        swish_slices(input, &mut y, &mut s);
        (
            FloatTensor::<Flex>::from_data(TensorData::new(y, shape.clone())),
            FloatTensor::<Flex>::from_data(TensorData::new(s, shape)),
        )
    }

    fn swish_slope_and_sigmoid(x: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if x.dtype() != DType::F32 {
            return composed_slope::<Self>(x);
        }
        let data = x.into_data();
        let shape = data.shape().clone();
        let input = f32s(&data);
        let (mut y, mut s) = (vec![0f32; input.len()], vec![0f32; input.len()]);
        swish_slices(input, &mut y, &mut s);
        let slope: Vec<f32> = s.iter().zip(&y).map(|(s, y)| s + y * (1.0 - s)).collect();
        let tensor = |v: Vec<f32>| FloatTensor::<Flex>::from_data(TensorData::new(v, shape.clone()));
        (tensor(slope), tensor(s))
    }

    fn swish_slope_backward(x: FloatTensor<Self>, s: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        if x.dtype() != DType::F32 {
            return composed_slope_backward::<Self>(x, s, grad);
        }
        let (x, s, g) = (x.into_data(), s.into_data(), grad.into_data());
        let shape = x.shape().clone();
        let mut out = f32s(&g).to_vec();
        for ((o, x), s) in out.iter_mut().zip(f32s(&x)).zip(f32s(&s)) {
            *o *= s * (1.0 - s) * (2.0 + x * (1.0 - 2.0 * s));
        }
        FloatTensor::<Flex>::from_data(TensorData::new(out, shape))
    }
}

impl<B: SwishBackend, C: CheckpointStrategy> SwishBackend for Autodiff<B, C> {
    fn swish(x: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct SwishGrad;

        impl<B: SwishBackend> Backward<B, 1> for SwishGrad {
            type State = (FloatTensor<B>, FloatTensor<B>);

            fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
                let (y, s) = ops.state;
                unary::<B, _>(ops.parents, ops.node, grads, |grad| B::swish_backward(y, s, grad));
            }
        }

        match SwishGrad.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (y, s) = B::swish_and_sigmoid(x.into_primitive());
                prep.finish((y.clone(), s), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::swish(x.into_primitive())),
        }
    }

    fn swish_slope(x: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct SlopeGrad;

        impl<B: SwishBackend> Backward<B, 1> for SlopeGrad {
            type State = (FloatTensor<B>, FloatTensor<B>);

            fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
                let (x, s) = ops.state;
                unary::<B, _>(ops.parents, ops.node, grads, |grad| B::swish_slope_backward(x, s, grad));
            }
        }

        match SlopeGrad.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let input = x.into_primitive();
                let (slope, s) = B::swish_slope_and_sigmoid(input.clone());
                prep.finish((input, s), slope)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::swish_slope(x.into_primitive())),
        }
    }
}

/// Swish on any device: the extension op above.
pub fn swish<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as SwishBackend>::swish(x.into_dispatch()))
}

/// swish′(x) = σ(x)·(1 + x·(1 − σ(x))) on any device, differentiable once more (GAIL's
/// gradient penalty differentiates it).
pub fn swish_slope<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as SwishBackend>::swish_slope(x.into_dispatch()))
}

/// y = x·σ(x) and s = σ(x) for every element, in blocks the compiler vectorises.
fn swish_slices(x: &[f32], y: &mut [f32], s: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has just been checked for the features the function is built with.
        return unsafe { swish_slices_avx2(x, y, s) };
    }
    swish_slices_portable(x, y, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn swish_slices_avx2(x: &[f32], y: &mut [f32], s: &mut [f32]) {
    swish_slices_portable(x, y, s)
}

#[inline(always)]
fn swish_slices_portable(x: &[f32], y: &mut [f32], s: &mut [f32]) {
    for ((x, y), s) in x.iter().zip(y.iter_mut()).zip(s.iter_mut()) {
        let sig = 1.0 / (1.0 + exp_approx(-*x));
        *s = sig;
        *y = *x * sig;
    }
}

/// e^x to about 2 ulp over the range where σ is not saturated, branch-free so that a
/// loop of it vectorises: x = n·ln 2 + r with |r| ≤ ln 2 / 2, e^r by its degree-6 Taylor
/// polynomial, 2^n assembled in the exponent bits. Inputs are clamped to ±87, beyond which
/// σ is 0 or 1 in f32 anyway.
#[inline(always)]
pub(crate) fn exp_approx(x: f32) -> f32 {
    let x = x.clamp(-87.0, 87.0);
    let n = (x * std::f32::consts::LOG2_E).round();
    // ln 2 split in a part exact in f32 and a correction (Cody and Waite).
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // 2^n from the biased exponent n + 127, an integer in [2, 253]: adding 2^23 puts it
    // in the low mantissa bits, which avoids a float-to-int conversion that does not
    // vectorise.
    let biased = (n + 127.0 + 8_388_608.0).to_bits() - 0x4B00_0000;
    let scale = f32::from_bits(biased << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::device::{CpuKind, cpu_device};
    use crate::learn::nn::tensor::{tensor2, to_vec};

    #[test]
    fn exp_approx_is_within_a_few_ulp_of_libm() {
        let mut worst = 0f32;
        for i in -8700..=8700 {
            let x = i as f32 * 0.01;
            let (a, b) = (exp_approx(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 4.0 * f32::EPSILON, "worst relative error {worst}");
    }

    /// `ours` and its hand-written backward equal `reference` (the same function composed
    /// from burn's ops) and burn's autodiff of it, on flex (the fast path) and ndarray (the
    /// composed default).
    fn assert_matches_composed(ours: fn(Tensor<2>) -> Tensor<2>, reference: fn(Tensor<2>) -> Tensor<2>) {
        for kind in [CpuKind::Flex, CpuKind::Ndarray] {
            let device = cpu_device(kind).autodiff();
            let values: Vec<f32> = (0..600).map(|i| (i as f32 - 300.0) * 0.037).collect();
            let x = tensor2(&values, 20, 30, &device).require_grad();
            let weights = tensor2(&values.iter().map(|v| v.sin()).collect::<Vec<_>>(), 20, 30, &device);
            let (a, b) = (ours(x.clone()), reference(x.clone()));
            let (ga, gb) = ((a.clone() * weights.clone()).sum().backward(), (b.clone() * weights).sum().backward());
            let close = |a: Tensor<2>, b: Tensor<2>, what: &str| {
                let (a, b) = (to_vec(a).unwrap(), to_vec(b).unwrap());
                for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        (p - q).abs() <= 1e-5 * (1.0 + q.abs()),
                        "{kind:?} {what}[{i}] (x = {}): {p} vs {q}",
                        values[i]
                    );
                }
            };
            close(a.inner(), b.inner(), "value");
            close(x.grad(&ga).unwrap(), x.grad(&gb).unwrap(), "gradient");
        }
    }

    #[test]
    fn swish_and_its_gradient_match_burns_silu() {
        assert_matches_composed(swish, burn::tensor::activation::silu);
    }

    /// swish′'s backward is swish″, checked against autodiff of the composed slope.
    #[test]
    fn swish_slope_and_its_gradient_match_burns_autodiff() {
        assert_matches_composed(swish_slope, |x| {
            let s = burn::tensor::activation::sigmoid(x.clone());
            s.clone() * (x * s.neg().add_scalar(1.0)).add_scalar(1.0)
        });
    }
}
