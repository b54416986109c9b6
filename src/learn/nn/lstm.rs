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
//!
//! A training sequence is one more op, [`lstm_sequence`]: every step of the recurrence
//! (`a_t = x_t·W_x + b + (h_{t-1}·k_t)·W_h`, the cell, `k_t` zeroing the memory where an
//! episode starts) forward and back through time in one autodiff node. Stepped with
//! tensor ops instead, each step read its input as a slice of the whole sequence's
//! projection, and the backward of a slice is a zero tensor of the whole projection with
//! the slice's gradient written in: 64 full-size zero fills and additions per trunk and
//! minibatch, a quarter of the proposed model's training time (`perf`, paper-6). Here the
//! backward slices only gradients that are not tracked, and `dW_h` is one product over
//! every step:
//!
//! ```text
//! dh'_t = dH_t + dh_{t+1},  (da_t, dc~_t) = cell backward,  dh_t = (da_t·W_hᵀ)·k_t,  dc_t = dc~_t·k_t
//! dx_t = da_t,  dW_h = Σ_t (h_{t-1}·k_t)ᵀ·da_t
//! ```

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
use burn::tensor::{DType, Shape, Slice, TensorData};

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

    /// The hidden states `[T·B, H]` of `T` steps of `B` rows, time-major (row `t·B + b`),
    /// from the projected inputs `xw` `[T·B, 4H]` (input weights and both biases applied),
    /// the recurrent weights `wh` `[H, 4H]`, the initial state `h0`, `c0` `[B, H]` and
    /// `keep` `[T, B]` (0 zeroes the memory before that step). Also returns what the
    /// backward needs: the masked previous `h` and `c` of every step `[T·B, H]` and the
    /// cell activations `[T·B, 5H]`.
    fn lstm_sequence_saving(
        xw: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        sequence_forward::<Self>(xw, wh, h0, c0, keep)
    }

    fn lstm_sequence(
        xw: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        Self::lstm_sequence_saving(xw, wh, h0, c0, keep).0
    }

    /// `(d xw, d wh)` from what the forward saved (`h_prev`, `c_prev`, `acts`), `keep`,
    /// `wh` and the hidden states' gradient `[T·B, H]`.
    fn lstm_sequence_backward(
        h_prev: FloatTensor<Self>,
        c_prev: FloatTensor<Self>,
        acts: FloatTensor<Self>,
        keep: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        sequence_backward::<Self>(h_prev, c_prev, acts, keep, wh, grad)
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

/// Rows `t·b..(t+1)·b` of a time-major `[T·b, ·]` tensor.
fn step_rows<B: Backend>(t: FloatTensor<B>, step: usize, b: usize) -> FloatTensor<B> {
    let cols = t.shape().dims::<2>()[1];
    B::float_slice(t, &[Slice::from(step * b..(step + 1) * b), Slice::from(0..cols)])
}

/// Step `step`'s column of `keep` `[T, b]`, as a `[b, h]` multiplier.
fn keep_at<B: Backend>(keep: &FloatTensor<B>, step: usize, b: usize, h: usize) -> FloatTensor<B> {
    let k = B::float_slice(keep.clone(), &[Slice::from(step..step + 1), Slice::from(0..b)]);
    B::float_expand(B::float_reshape(k, Shape::new([b, 1])), Shape::new([b, h]))
}

fn sequence_forward<B: LstmBackend>(
    xw: FloatTensor<B>,
    wh: FloatTensor<B>,
    h0: FloatTensor<B>,
    c0: FloatTensor<B>,
    keep: FloatTensor<B>,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let [steps, b] = keep.shape().dims::<2>();
    let h = h0.shape().dims::<2>()[1];
    let (mut hs, mut h_prev, mut c_prev, mut acts) = (vec![], vec![], vec![], vec![]);
    let (mut h_t, mut c_t) = (h0, c0);
    for t in 0..steps {
        let k = keep_at::<B>(&keep, t, b, h);
        let hm = B::float_mul(h_t, k.clone());
        let cm = B::float_mul(c_t, k);
        let gates = B::float_add(step_rows::<B>(xw.clone(), t, b), B::float_matmul(hm.clone(), wh.clone()));
        let (hc, saved) = B::lstm_cell_saving(gates, cm.clone());
        (h_t, c_t) = (block::<B>(hc.clone(), b, h, 0), block::<B>(hc, b, h, 1));
        hs.push(h_t.clone());
        h_prev.push(hm);
        c_prev.push(cm);
        acts.push(saved);
    }
    (B::float_cat(hs, 0), B::float_cat(h_prev, 0), B::float_cat(c_prev, 0), B::float_cat(acts, 0))
}

fn sequence_backward<B: LstmBackend>(
    h_prev: FloatTensor<B>,
    c_prev: FloatTensor<B>,
    acts: FloatTensor<B>,
    keep: FloatTensor<B>,
    wh: FloatTensor<B>,
    grad: FloatTensor<B>,
) -> (FloatTensor<B>, FloatTensor<B>) {
    let [steps, b] = keep.shape().dims::<2>();
    let h = h_prev.shape().dims::<2>()[1];
    let wh_t = B::float_transpose(wh);
    // What step t+1 sends back to step t's outputs; nothing after the last step.
    let mut dh_next: Option<FloatTensor<B>> = None;
    let mut dc_next = B::float_zeros(Shape::new([b, h]), &grad.device(), grad.dtype().into());
    let mut d_gates = Vec::with_capacity(steps);
    for t in (0..steps).rev() {
        let dh = step_rows::<B>(grad.clone(), t, b);
        let dh = match dh_next {
            Some(next) => B::float_add(dh, next),
            None => dh,
        };
        let (da, dc) = B::lstm_cell_backward(
            step_rows::<B>(acts.clone(), t, b),
            step_rows::<B>(c_prev.clone(), t, b),
            B::float_cat(vec![dh, dc_next], 1),
        );
        let k = keep_at::<B>(&keep, t, b, h);
        dh_next = Some(B::float_mul(B::float_matmul(da.clone(), wh_t.clone()), k.clone()));
        dc_next = B::float_mul(dc, k);
        d_gates.push(da);
    }
    d_gates.reverse();
    let d_xw = B::float_cat(d_gates, 0);
    let d_wh = B::float_matmul(B::float_transpose(h_prev), d_xw.clone());
    (d_xw, d_wh)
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

    /// Differentiates `xw` and `wh` only: the initial state and `keep` are the rollout's
    /// stored memories and episode starts, inputs as in ML-Agents.
    fn lstm_sequence(
        xw: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct SequenceGrad;

        impl<B: LstmBackend> Backward<B, 2> for SequenceGrad {
            /// `h_prev`, `c_prev`, `acts`, `keep`, `wh`.
            type State = [FloatTensor<B>; 5];

            fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
                let [h_prev, c_prev, acts, keep, wh] = ops.state;
                let grad = grads.consume::<B>(&ops.node);
                let (d_xw, d_wh) = B::lstm_sequence_backward(h_prev, c_prev, acts, keep, wh, grad);
                let [xw_node, wh_node] = ops.parents;
                if let Some(node) = xw_node {
                    grads.register::<B>(node.id, d_xw);
                }
                if let Some(node) = wh_node {
                    grads.register::<B>(node.id, d_wh);
                }
            }
        }

        let (h0, c0, keep) = (h0.into_primitive(), c0.into_primitive(), keep.into_primitive());
        match SequenceGrad.prepare::<C>([xw.node(), wh.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let wh = wh.into_primitive();
                let (hs, h_prev, c_prev, acts) =
                    B::lstm_sequence_saving(xw.into_primitive(), wh.clone(), h0, c0, keep.clone());
                prep.finish([h_prev, c_prev, acts, keep, wh], hs)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::lstm_sequence(xw.into_primitive(), wh.into_primitive(), h0, c0, keep))
            }
        }
    }
}

/// One LSTM cell step's nonlinear part on any device: `(h' | c')` `[B, 2H]` from the gate
/// pre-activations `[B, 4H]` and the old cell state `[B, H]`.
pub fn lstm_cell(gates: Tensor<2>, c: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as LstmBackend>::lstm_cell(gates.into_dispatch(), c.into_dispatch()))
}

/// A whole sequence of LSTM steps on any device (see [`LstmBackend::lstm_sequence_saving`]
/// for the shapes): the hidden states `[T·B, H]`, time-major.
pub fn lstm_sequence(xw: Tensor<2>, wh: Tensor<2>, h0: Tensor<2>, c0: Tensor<2>, keep: Tensor<2>) -> Tensor<2> {
    let d = |t: Tensor<2>| t.into_dispatch();
    Tensor::from_dispatch(<Dispatch as LstmBackend>::lstm_sequence(d(xw), d(wh), d(h0), d(c0), d(keep)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::device::{CpuKind, cpu_device};
    use crate::learn::nn::tensor::{tensor2, to_vec};
    use burn::tensor::activation::{sigmoid as sig, tanh as th};

    /// Every element of `ours` within `tolerance` (relative, plus as much absolute) of `theirs`.
    fn assert_close(ours: Tensor<2>, theirs: Tensor<2>, tolerance: f32, what: &str) {
        for (k, (p, q)) in to_vec(ours).unwrap().iter().zip(&to_vec(theirs).unwrap()).enumerate() {
            assert!((p - q).abs() <= tolerance * (1.0 + q.abs()), "{what}[{k}]: {p} vs {q}");
        }
    }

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
            let close = |a, b, what: &str| assert_close(a, b, 2e-5, &format!("{kind:?} {what}"));
            close(ours.inner(), theirs.inner(), "(h, c)");
            close(gates.grad(&ga).unwrap(), gates.grad(&gb).unwrap(), "d gates");
            close(c.grad(&ga).unwrap(), c.grad(&gb).unwrap(), "d c");
        }
    }

    /// The recurrence stepped with burn's ops, as `Trunk::forward_sequences` did.
    fn reference_sequence(xw: Tensor<2>, wh: Tensor<2>, h0: Tensor<2>, c0: Tensor<2>, keep: Tensor<2>) -> Tensor<2> {
        let ([steps, b], h, g) = (keep.dims(), h0.dims()[1], xw.dims()[1]);
        let (mut h_t, mut c_t) = (h0, c0);
        let mut outs = vec![];
        for t in 0..steps {
            let k = keep.clone().slice([t..t + 1, 0..b]).reshape([b, 1]);
            let (hm, cm) = (h_t * k.clone(), c_t * k);
            let gates = xw.clone().slice([t * b..(t + 1) * b, 0..g]) + hm.matmul(wh.clone());
            let hc = reference(gates, cm);
            (h_t, c_t) = (hc.clone().slice([0..b, 0..h]), hc.slice([0..b, h..2 * h]));
            outs.push(h_t.clone());
        }
        Tensor::cat(outs, 0)
    }

    /// The sequence op and its backward through time equal the stepped recurrence and its
    /// autodiff, memory resets (`keep` = 0) inside the sequence included.
    #[test]
    fn the_sequence_op_and_its_gradient_match_the_stepped_recurrence() {
        for kind in [CpuKind::Flex, CpuKind::Ndarray] {
            let device = cpu_device(kind).autodiff();
            let (steps, b, h) = (6, 3, 4);
            let wave = |n: usize, k: f32| (0..n).map(|j| ((j as f32 + 1.0) * k).sin()).collect::<Vec<_>>();
            let xw = tensor2(&wave(steps * b * 4 * h, 0.37), steps * b, 4 * h, &device).require_grad();
            let wh = tensor2(&wave(h * 4 * h, 0.53), h, 4 * h, &device).require_grad();
            let h0 = tensor2(&wave(b * h, 0.71), b, h, &device);
            let c0 = tensor2(&wave(b * h, 0.29), b, h, &device);
            // Row 1 starts an episode at step 2, row 2 at step 4.
            let mut k = vec![1f32; steps * b];
            (k[2 * b + 1], k[4 * b + 2]) = (0.0, 0.0);
            let keep = tensor2(&k, steps, b, &device);
            let weights = tensor2(&wave(steps * b * h, 1.3), steps * b, h, &device);
            let ours = lstm_sequence(xw.clone(), wh.clone(), h0.clone(), c0.clone(), keep.clone());
            let theirs = reference_sequence(xw.clone(), wh.clone(), h0, c0, keep);
            let ga = (ours.clone() * weights.clone()).sum().backward();
            let gb = (theirs.clone() * weights).sum().backward();
            let close = |a, b, what: &str| assert_close(a, b, 5e-5, &format!("{kind:?} {what}"));
            close(ours.inner(), theirs.inner(), "h");
            close(xw.grad(&ga).unwrap(), xw.grad(&gb).unwrap(), "d xw");
            close(wh.grad(&ga).unwrap(), wh.grad(&gb).unwrap(), "d wh");
        }
    }
}
