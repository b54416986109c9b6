//! The LSTM cell's nonlinear part as one backend extension op, like [`super::swish`].
//!
//! Why: written with burn's tensor ops, one cell step is four slices, three sigmoids, two
//! tanh and five products, each its own autodiff node with a libm `exp` per element on
//! flex; over a 64-step training sequence that is about a thousand graph nodes per trunk
//! and minibatch, and the proposed model trained at 1.6 k decisions/s on paper-6 × 64.
//! Here one op takes the gate pre-activations `[B, 4H]` (input, forget, cell, output)
//! and the old cell state `[B, H]`, and returns the new `(h | c)` side by side `[B, 2H]`.
//! Its backward is written out:
//!
//! ```text
//! i = σ(a_i), f = σ(a_f), g = tanh(a_g), o = σ(a_o),  c' = f·c + i·g,  h' = o·tanh(c')
//! dc'* = dc' + dh'·o·(1 − tanh²c')
//! da_i = dc'*·g·i(1−i)   da_f = dc'*·c·f(1−f)   da_g = dc'*·i·(1−g²)   da_o = dh'·tanh(c')·o(1−o)
//! dc = dc'*·f
//! ```
//!
//! On flex the forward and backward are plain loops over the rows with the vectorised
//! `exp` of `swish.rs`; other backends (wgpu, ndarray) compose the same maths from their
//! own ops.

#![allow(deprecated)] // ndarray routes here too (`lifters bench-nn` measures it)

use super::swish::exp_approx;
use burn::backend::NdArray;
use burn::backend::TensorMetadata as _;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Dispatch, Flex, backend_extension};
use burn::prelude::*;
use burn::tensor::{DType, Slice, TensorData};

#[backend_extension(Flex, NdArray, Cube, Autodiff)]
pub trait LstmBackend: Backend {
    /// `(h' | c')` `[B, 2H]`, and what the backward pass needs: `(i | f | g | o | tanh c')`
    /// `[B, 5H]`.
    fn lstm_cell_saving(gates: FloatTensor<Self>, c: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        composed_forward::<Self>(gates, c)
    }

    fn lstm_cell(gates: FloatTensor<Self>, c: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::lstm_cell_saving(gates, c).0
    }

    /// `(d gates, d c)` from the saved activations, the old cell state and `d(h' | c')`.
    fn lstm_cell_backward(
        saved: FloatTensor<Self>,
        c: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        composed_backward::<Self>(saved, c, grad)
    }
}

/// Columns `k·h..(k+1)·h` of a `[b, ·]` tensor.
fn block<B: Backend>(t: FloatTensor<B>, b: usize, h: usize, k: usize) -> FloatTensor<B> {
    B::float_slice(t, &[Slice::from(0..b), Slice::from(k * h..(k + 1) * h)])
}

fn one_minus<B: Backend>(t: FloatTensor<B>) -> FloatTensor<B> {
    B::float_add_scalar(B::float_neg(t), 1.0.into())
}

fn composed_forward<B: Backend>(gates: FloatTensor<B>, c: FloatTensor<B>) -> (FloatTensor<B>, FloatTensor<B>) {
    let [b, four_h] = gates.shape().dims::<2>();
    let h = four_h / 4;
    let i = B::sigmoid(block::<B>(gates.clone(), b, h, 0));
    let f = B::sigmoid(block::<B>(gates.clone(), b, h, 1));
    let g = B::float_tanh(block::<B>(gates.clone(), b, h, 2));
    let o = B::sigmoid(block::<B>(gates, b, h, 3));
    let c2 = B::float_add(B::float_mul(f.clone(), c), B::float_mul(i.clone(), g.clone()));
    let tc = B::float_tanh(c2.clone());
    let h2 = B::float_mul(o.clone(), tc.clone());
    (B::float_cat(vec![h2, c2], 1), B::float_cat(vec![i, f, g, o, tc], 1))
}

fn composed_backward<B: Backend>(
    saved: FloatTensor<B>,
    c: FloatTensor<B>,
    grad: FloatTensor<B>,
) -> (FloatTensor<B>, FloatTensor<B>) {
    let [b, five_h] = saved.shape().dims::<2>();
    let h = five_h / 5;
    let s = |k: usize| block::<B>(saved.clone(), b, h, k);
    let (i, f, g, o, tc) = (s(0), s(1), s(2), s(3), s(4));
    let dh = block::<B>(grad.clone(), b, h, 0);
    let dc2 = block::<B>(grad, b, h, 1);
    let dc_total = B::float_add(
        dc2,
        B::float_mul(B::float_mul(dh.clone(), o.clone()), one_minus::<B>(B::float_mul(tc.clone(), tc.clone()))),
    );
    let sig_slope = |x: FloatTensor<B>| B::float_mul(x.clone(), one_minus::<B>(x));
    let di = B::float_mul(B::float_mul(dc_total.clone(), g.clone()), sig_slope(i.clone()));
    let df = B::float_mul(B::float_mul(dc_total.clone(), c), sig_slope(f.clone()));
    let dg = B::float_mul(B::float_mul(dc_total.clone(), i), one_minus::<B>(B::float_mul(g.clone(), g)));
    let d_o = B::float_mul(B::float_mul(dh, tc), sig_slope(o));
    (B::float_cat(vec![di, df, dg, d_o], 1), B::float_mul(dc_total, f))
}

impl LstmBackend for NdArray {}
impl LstmBackend for burn::backend::Cube {}

/// The rows of an f32 flex tensor.
fn host(t: FloatTensor<Flex>) -> (Vec<usize>, Vec<f32>) {
    let data = t.into_data();
    let shape = data.shape().to_vec();
    (shape, data.into_vec::<f32>().expect("an f32 tensor has f32 data"))
}

fn flex(values: Vec<f32>, rows: usize, cols: usize) -> FloatTensor<Flex> {
    FloatTensor::<Flex>::from_data(TensorData::new(values, [rows, cols]))
}

#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp_approx(-x))
}

#[inline(always)]
fn tanh(x: f32) -> f32 {
    2.0 * sigmoid(2.0 * x) - 1.0
}

/// Whether the loops below may run their AVX2 + FMA builds, in which they (and
/// `exp_approx`'s rounding) vectorise.
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn forward_rows_avx2(a: &[f32], c: &[f32], hc: &mut [f32], saved: &mut [f32], h: usize) {
    forward_rows(a, c, hc, saved, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn backward_rows_avx2(s: &[f32], c: &[f32], d: &[f32], da: &mut [f32], dc: &mut [f32], h: usize) {
    backward_rows(s, c, d, da, dc, h)
}

/// The cell forward of every row: gates `a` `[B, 4H]`, old `c` `[B, H]` into `hc` and `saved`.
#[inline(always)]
fn forward_rows(a: &[f32], c: &[f32], hc: &mut [f32], saved: &mut [f32], h: usize) {
    for (((a, c), out), keep) in
        a.chunks_exact(4 * h).zip(c.chunks_exact(h)).zip(hc.chunks_exact_mut(2 * h)).zip(saved.chunks_exact_mut(5 * h))
    {
        for k in 0..h {
            let (i, f, g, o) = (sigmoid(a[k]), sigmoid(a[h + k]), tanh(a[2 * h + k]), sigmoid(a[3 * h + k]));
            let c2 = f * c[k] + i * g;
            let tc = tanh(c2);
            out[k] = o * tc;
            out[h + k] = c2;
            (keep[k], keep[h + k], keep[2 * h + k], keep[3 * h + k], keep[4 * h + k]) = (i, f, g, o, tc);
        }
    }
}

/// The cell backward of every row (see the module docs for the formulas).
#[inline(always)]
fn backward_rows(s: &[f32], c: &[f32], d: &[f32], da: &mut [f32], dc: &mut [f32], h: usize) {
    let rows = s.chunks_exact(5 * h).zip(c.chunks_exact(h)).zip(d.chunks_exact(2 * h));
    for (((s, c), d), (da, dc)) in rows.zip(da.chunks_exact_mut(4 * h).zip(dc.chunks_exact_mut(h))) {
        for k in 0..h {
            let (i, f, g, o, tc) = (s[k], s[h + k], s[2 * h + k], s[3 * h + k], s[4 * h + k]);
            let (dh, dc2) = (d[k], d[h + k]);
            let total = dc2 + dh * o * (1.0 - tc * tc);
            da[k] = total * g * i * (1.0 - i);
            da[h + k] = total * c[k] * f * (1.0 - f);
            da[2 * h + k] = total * i * (1.0 - g * g);
            da[3 * h + k] = dh * tc * o * (1.0 - o);
            dc[k] = total * f;
        }
    }
}

impl LstmBackend for Flex {
    fn lstm_cell_saving(gates: FloatTensor<Self>, c: FloatTensor<Self>) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if gates.dtype() != DType::F32 || c.dtype() != DType::F32 {
            return composed_forward::<Self>(gates, c);
        }
        let (shape, a) = host(gates);
        let (_, c) = host(c);
        let (b, h) = (shape[0], shape[1] / 4);
        let mut hc = vec![0f32; b * 2 * h];
        let mut saved = vec![0f32; b * 5 * h];
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has the features the function is built with (just checked).
            unsafe { forward_rows_avx2(&a, &c, &mut hc, &mut saved, h) };
            return (flex(hc, b, 2 * h), flex(saved, b, 5 * h));
        }
        forward_rows(&a, &c, &mut hc, &mut saved, h);
        (flex(hc, b, 2 * h), flex(saved, b, 5 * h))
    }

    fn lstm_cell_backward(
        saved: FloatTensor<Self>,
        c: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if saved.dtype() != DType::F32 || grad.dtype() != DType::F32 {
            return composed_backward::<Self>(saved, c, grad);
        }
        let (shape, s) = host(saved);
        let (_, c) = host(c);
        let (_, d) = host(grad);
        let (b, h) = (shape[0], shape[1] / 5);
        let mut da = vec![0f32; b * 4 * h];
        let mut dc = vec![0f32; b * h];
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has the features the function is built with (just checked).
            unsafe { backward_rows_avx2(&s, &c, &d, &mut da, &mut dc, h) };
            return (flex(da, b, 4 * h), flex(dc, b, h));
        }
        backward_rows(&s, &c, &d, &mut da, &mut dc, h);
        (flex(da, b, 4 * h), flex(dc, b, h))
    }
}

impl<B: LstmBackend, C: CheckpointStrategy> LstmBackend for Autodiff<B, C> {
    fn lstm_cell(gates: FloatTensor<Self>, c: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct CellGrad;

        impl<B: LstmBackend> Backward<B, 2> for CellGrad {
            /// The saved activations and the old cell state.
            type State = (FloatTensor<B>, FloatTensor<B>);

            fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
                let (saved, c) = ops.state;
                let grad = grads.consume::<B>(&ops.node);
                let (d_gates, d_c) = B::lstm_cell_backward(saved, c, grad);
                let [gates_node, c_node] = ops.parents;
                if let Some(node) = gates_node {
                    grads.register::<B>(node.id, d_gates);
                }
                if let Some(node) = c_node {
                    grads.register::<B>(node.id, d_c);
                }
            }
        }

        match CellGrad.prepare::<C>([gates.node(), c.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let c_old = c.into_primitive();
                let (hc, saved) = B::lstm_cell_saving(gates.into_primitive(), c_old.clone());
                prep.finish((saved, c_old), hc)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::lstm_cell(gates.into_primitive(), c.into_primitive())),
        }
    }
}

/// One LSTM cell step's nonlinear part on any device: `(h' | c')` `[B, 2H]` from the gate
/// pre-activations `[B, 4H]` and the old cell state `[B, H]`.
pub fn lstm_cell(gates: Tensor<2>, c: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as LstmBackend>::lstm_cell(gates.into_dispatch(), c.into_dispatch()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::device::{CpuKind, cpu_device};
    use crate::learn::{tensor2, to_vec};
    use burn::tensor::activation::{sigmoid as sig, tanh as th};

    /// The cell written with burn's own ops, as `LstmCell::step` was.
    fn reference(gates: Tensor<2>, c: Tensor<2>) -> Tensor<2> {
        let [b, four_h] = gates.dims();
        let h = four_h / 4;
        let part = |k: usize| gates.clone().slice([0..b, k * h..(k + 1) * h]);
        let (i, f, g, o) = (sig(part(0)), sig(part(1)), th(part(2)), sig(part(3)));
        let c2 = f * c + i * g;
        let h2 = o * th(c2.clone());
        Tensor::cat(vec![h2, c2], 1)
    }

    /// The fused op and its hand-written backward equal the cell composed from burn's
    /// ops and its autodiff, on flex (the fast path) and ndarray (the composed default).
    #[test]
    fn the_fused_cell_and_its_gradient_match_the_composed_cell() {
        for kind in [CpuKind::Flex, CpuKind::Ndarray] {
            let device = cpu_device(kind).autodiff();
            let (b, h) = (7, 5);
            let wave = |n: usize, k: f32| (0..n).map(|j| ((j as f32 + 1.0) * k).sin() * 3.0).collect::<Vec<_>>();
            let gates = tensor2(&wave(b * 4 * h, 0.37), b, 4 * h, &device).require_grad();
            let c = tensor2(&wave(b * h, 0.91), b, h, &device).require_grad();
            let weights = tensor2(&wave(b * 2 * h, 1.3), b, 2 * h, &device);
            let ours = lstm_cell(gates.clone(), c.clone());
            let theirs = reference(gates.clone(), c.clone());
            let ga = (ours.clone() * weights.clone()).sum().backward();
            let gb = (theirs.clone() * weights).sum().backward();
            let close = |a: Tensor<2>, b: Tensor<2>, what: &str| {
                for (k, (p, q)) in to_vec(a).unwrap().iter().zip(&to_vec(b).unwrap()).enumerate() {
                    assert!((p - q).abs() <= 2e-5 * (1.0 + q.abs()), "{kind:?} {what}[{k}]: {p} vs {q}");
                }
            };
            close(ours.inner(), theirs.inner(), "(h, c)");
            close(gates.grad(&ga).unwrap(), gates.grad(&gb).unwrap(), "d gates");
            close(c.grad(&ga).unwrap(), c.grad(&gb).unwrap(), "d c");
        }
    }
}
