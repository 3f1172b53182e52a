//! One dense layer, `y = act(x·W + b)` with `act` tanh or the identity, as a single burn
//! operation: a backend extension (`#[backend_extension]`) with its own backward pass on burn's
//! autodiff backend.
//!
//! Why: the actor-critic is two small MLPs (64 units) trained on minibatches of 64, where the
//! work per operation is tiny and burn's composed layer (matmul, broadcast add, tanh, each with
//! its own autodiff node and a tanh recomputed by libm in the backward pass) cost most of the
//! update: a profile of the CleanRL preset put half of it in `tanhf`/`expm1f`. Here the
//! forward pass is one matmul plus one fused pass (bias + tanh, vectorizable), and the backward
//! pass reuses the saved output (tanh' = 1 − y²): two matmuls and one row sum. It stays inside
//! burn's autodiff graph (the gradients reach `GradientsParams` and burn's Adam as before).
//!
//! On the Flex backend (pgae's default, native and in the page) the fused kernels run on the
//! tensors' storage; on any other device ([`is_flex`]: `--device ndarray`) [`dense`] composes
//! burn's own operations, so every backend gives the same numbers to rounding.

#[cfg(target_arch = "x86_64")]
use super::has_avx2_fma;
#[cfg(not(target_arch = "wasm32"))]
use super::{Mat, flex_f32};
use super::{f32s, is_flex, whole_f32};
use burn::backend::TensorMetadata;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{Autodiff, Backend, Flex, backend_extension, tensor::FloatTensor};
use burn::prelude::*;
use burn::tensor::{DType, Shape};

/// The fused dense layer's operations, per backend.
#[backend_extension(Flex, Autodiff)]
pub trait DenseOps: Backend {
    /// `act(x·W + b)`: `x` is `[B, I]`, `w` `[I, O]`, `b` `[O]`; tanh when `tanh`.
    fn dense(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        tanh: bool,
    ) -> FloatTensor<Self>;

    /// The gradient before a tanh, `gy·(1 − y²)`, from the layer's output `y` and the
    /// gradient `gy` at it.
    fn tanh_backward(y: FloatTensor<Self>, gy: FloatTensor<Self>) -> FloatTensor<Self>;

    /// W's gradient `xᵀ·gz` `[I, O]` from the input `x` `[B, I]` and the gradient `gz`
    /// `[B, O]` before the activation.
    fn dense_grad_w(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self>;

    /// x's gradient `gz·Wᵀ` `[B, I]`.
    fn dense_grad_x(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self>;

    /// b's gradient: `gz` `[B, O]` summed over its rows, `[O]`.
    fn dense_grad_b(gz: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// The layer from burn's own operations (Flex tensors of other dtypes than f32).
fn dense_composed<B: Backend>(
    x: FloatTensor<B>,
    w: FloatTensor<B>,
    b: FloatTensor<B>,
    tanh: bool,
) -> FloatTensor<B> {
    let o = b.shape()[0];
    let z = B::float_add(
        B::float_matmul(x, w),
        B::float_reshape(b, Shape::new([1, o])),
    );
    if tanh { B::float_tanh(z) } else { z }
}

fn tanh_backward_composed<B: Backend>(y: FloatTensor<B>, gy: FloatTensor<B>) -> FloatTensor<B> {
    let y2 = B::float_mul(y.clone(), y);
    let one_minus = B::float_add_scalar(B::float_neg(y2), 1.0f32.into());
    B::float_mul(gy, one_minus)
}

fn dense_grad_w_composed<B: Backend>(x: FloatTensor<B>, gz: FloatTensor<B>) -> FloatTensor<B> {
    B::float_matmul(B::float_transpose(x), gz)
}

fn dense_grad_x_composed<B: Backend>(gz: FloatTensor<B>, w: FloatTensor<B>) -> FloatTensor<B> {
    B::float_matmul(gz, B::float_transpose(w))
}

fn dense_grad_b_composed<B: Backend>(gz: FloatTensor<B>) -> FloatTensor<B> {
    let o = gz.shape()[1];
    B::float_reshape(B::float_sum_dim(gz, 0), Shape::new([o]))
}

/// A 2-d f32 Flex tensor's `[rows, cols]` and its values, when it is contiguous.
#[cfg(not(target_arch = "wasm32"))]
fn matrix(t: &burn_flex::FlexTensor) -> Option<(usize, usize, &[f32])> {
    let shape = t.shape();
    (shape.num_dims() == 2)
        .then(|| f32s(t).map(|v| (shape[0], shape[1], v)))
        .flatten()
}

/// `a [m × k] · b [k × n]` as a new `[m, n]` Flex tensor (a gradient of the layer).
#[cfg(not(target_arch = "wasm32"))]
fn gemm_tensor(m: usize, n: usize, k: usize, a: Mat, b: Mat) -> burn_flex::FlexTensor {
    flex_f32(super::gemm_new(m, n, k, a, b), vec![m, n])
}

/// `act(x·W + b)` on row-major host slices, `x` `[rows, i]`, `w` `[i, o]`, `bias` `[o]`:
/// the GEMM into a fresh Vec, then one pass adding the bias (and taking the tanh) in place
/// (writing the bias rows first for the GEMM to add to cost a memcpy call per row: 1.6 % of
/// a CartPole run). The Flex layer computes exactly this, and so does the acting copy
/// (`policy::HostMlp`), so the two give the same bits.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) fn dense_rows(
    xs: &[f32],
    rows: usize,
    i: usize,
    ws: &[f32],
    bias: &[f32],
    tanh: bool,
) -> Vec<f32> {
    let o = bias.len();
    let mut out = product_rows(xs, rows, i, ws, o);
    if tanh {
        bias_tanh_in_place(&mut out, bias);
    } else {
        for row in out.chunks_exact_mut(o.max(1)) {
            for (v, b) in row.iter_mut().zip(bias) {
                *v += b;
            }
        }
    }
    out
}

/// Below this many rows (acting: one row per env) a layer whose width is a multiple of
/// [`SMALL_CHUNK`] takes [`small_rows_fma`] on AVX2 + FMA CPUs instead of the GEMM, whose set-up
/// (packing, blocking) cost more than the products at 8 rows: 26k instructions per CartPole
/// action for 36k multiply-adds.
#[cfg(not(target_arch = "wasm32"))]
const SMALL_ROWS: usize = 32;

/// The columns one pass of [`small_rows_fma`] keeps in registers (8 AVX2 registers).
#[cfg(not(target_arch = "wasm32"))]
const SMALL_CHUNK: usize = 64;

/// `x [rows × i] · W [i × o]`, row-major, as a new Vec: [`small_rows_fma`] for few rows of a
/// wide enough layer where the CPU has AVX2 + FMA, else the GEMM. The two round differently,
/// so a row's values depend on the batch it comes in (not on anything else): the acting copy
/// and the Flex layer, given the same rows, still give the same bits.
#[cfg(not(target_arch = "wasm32"))]
fn product_rows(xs: &[f32], rows: usize, i: usize, ws: &[f32], o: usize) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if rows < SMALL_ROWS && i > 0 && o > 0 && o.is_multiple_of(SMALL_CHUNK) && has_avx2_fma() {
        assert!(
            xs.len() >= rows * i && ws.len() >= i * o,
            "dense: operands too small"
        );
        let mut out = vec![0.0f32; rows * o];
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { small_rows_fma(&mut out, xs, ws, i, o) };
        return out;
    }
    super::gemm_new(rows, o, i, Mat::rows(xs, i), Mat::rows(ws, o))
}

/// `out [rows × n] = x [rows × k] · W [k × n]` (row-major; `n` a multiple of [`SMALL_CHUNK`]),
/// row by row: [`SMALL_CHUNK`] accumulators per pass, each a chain of fused multiply-adds
/// over k in order from 0.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn small_rows_fma(out: &mut [f32], xs: &[f32], ws: &[f32], k: usize, n: usize) {
    for (o, a) in out.chunks_exact_mut(n).zip(xs.chunks_exact(k)) {
        for j in (0..n).step_by(SMALL_CHUNK) {
            let mut acc = [0.0f32; SMALL_CHUNK];
            for (kk, &av) in a.iter().enumerate() {
                let w = &ws[kk * n + j..kk * n + j + SMALL_CHUNK];
                for (c, &wv) in acc.iter_mut().zip(w) {
                    *c = av.mul_add(wv, *c);
                }
            }
            o[j..j + SMALL_CHUNK].copy_from_slice(&acc);
        }
    }
}

/// `act(x·W + b)` for burn tensors (any device; differentiable on autodiff devices).
pub fn dense(x: Tensor<2>, w: Tensor<2>, b: Tensor<1>, tanh: bool) -> Tensor<2> {
    if !is_flex(&x.device()) {
        let z = x.matmul(w) + b.unsqueeze_dim(0);
        return if tanh { z.tanh() } else { z };
    }
    let y = <burn::backend::Dispatch as DenseOps>::dense(
        x.into_dispatch(),
        w.into_dispatch(),
        b.into_dispatch(),
        tanh,
    );
    Tensor::from_dispatch(y)
}

impl DenseOps for Flex {
    fn dense(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        tanh: bool,
    ) -> FloatTensor<Self> {
        use burn::backend::ops::FloatTensorOps;
        if x.dtype() != DType::F32 || w.dtype() != DType::F32 || f32s(&b).is_none() {
            return dense_composed::<Flex>(x, w, b, tanh);
        }
        let o = b.shape()[0];
        // The GEMM straight into a Vec that starts as the bias rows (burn-flex's matmul would
        // allocate its output through an aligning copy and take a second pass for the bias).
        #[cfg(not(target_arch = "wasm32"))]
        if let (Some((rows, i, xs)), Some((wi, wo, ws))) = (matrix(&x), matrix(&w))
            && wi == i
            && wo == o
        {
            let out = dense_rows(xs, rows, i, ws, f32s(&b).expect("checked above"), tanh);
            return flex_f32(out, vec![rows, o]);
        }
        let mut z = whole_f32(Flex::float_matmul(x, w));
        let bias = f32s(&b).expect("checked above");
        let out = z.storage_mut::<f32>();
        for row in out.chunks_exact_mut(o) {
            for (v, bb) in row.iter_mut().zip(bias) {
                *v += bb;
            }
            if tanh {
                tanh_in_place(row);
            }
        }
        z
    }

    fn tanh_backward(y: FloatTensor<Self>, gy: FloatTensor<Self>) -> FloatTensor<Self> {
        if gy.dtype() != DType::F32 || f32s(&y).is_none() || y.shape() != gy.shape() {
            return tanh_backward_composed::<Flex>(y, gy);
        }
        let mut g = whole_f32(gy);
        let ys = f32s(&y).expect("checked above");
        // Copy-on-write: a gradient shared elsewhere is copied first.
        tanh_grad_in_place(g.storage_mut::<f32>(), ys);
        g
    }

    fn dense_grad_w(x: FloatTensor<Self>, gz: FloatTensor<Self>) -> FloatTensor<Self> {
        #[cfg(not(target_arch = "wasm32"))]
        if let (Some((b, i, xs)), Some((gb, o, gs))) = (matrix(&x), matrix(&gz))
            && gb == b
        {
            return gemm_tensor(i, o, b, Mat::t(xs, i), Mat::rows(gs, o));
        }
        dense_grad_w_composed::<Flex>(x, gz)
    }

    fn dense_grad_x(gz: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        #[cfg(not(target_arch = "wasm32"))]
        if let (Some((b, o, gs)), Some((i, wo, ws))) = (matrix(&gz), matrix(&w))
            && wo == o
        {
            return gemm_tensor(b, i, o, Mat::rows(gs, o), Mat::t(ws, o));
        }
        dense_grad_x_composed::<Flex>(gz, w)
    }

    fn dense_grad_b(gz: FloatTensor<Self>) -> FloatTensor<Self> {
        #[cfg(not(target_arch = "wasm32"))]
        if let Some((_, o, gs)) = matrix(&gz)
            && o > 0
        {
            let mut out = vec![0.0f32; o];
            column_sums(&mut out, gs);
            return flex_f32(out, vec![o]);
        }
        dense_grad_b_composed::<Flex>(gz)
    }
}

avx2_kernel! {
    /// `g ← g·(1 − y²)`, tanh's derivative from its output.
    fn tanh_grad_in_place(gs: &mut [f32], ys: &[f32]) {
        for (g, y) in gs.iter_mut().zip(ys) {
            *g *= 1.0 - y * y;
        }
    }
}

avx2_kernel! {
    /// `out[j] += Σ_r g[r, j]` over the rows of `g` (rows `out.len()` wide), row by row.
    #[cfg(not(target_arch = "wasm32"))]
    fn column_sums(out: &mut [f32], gs: &[f32]) {
        for row in gs.chunks_exact(out.len()) {
            for (s, g) in out.iter_mut().zip(row) {
                *s += g;
            }
        }
    }
}

impl<B: Backend + DenseOps, C: CheckpointStrategy> DenseOps for Autodiff<B, C> {
    fn dense(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        tanh: bool,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Dense;

        impl<B: Backend + DenseOps> Backward<B, 3> for Dense {
            /// x (for W's gradient), W (for x's), the output y (for tanh'), tanh.
            type State = (
                Option<FloatTensor<B>>,
                Option<FloatTensor<B>>,
                FloatTensor<B>,
                bool,
            );

            fn backward(
                self,
                ops: Ops<Self::State, 3>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (x, w, y, tanh) = ops.state;
                let [node_x, node_w, node_b] = ops.parents;
                let gy = grads.consume::<B>(&ops.node);
                let gz = if tanh { B::tanh_backward(y, gy) } else { gy };
                if let (Some(node), Some(x)) = (node_w, x) {
                    grads.register::<B>(node.id, B::dense_grad_w(x, gz.clone()));
                }
                if let Some(node) = node_b {
                    grads.register::<B>(node.id, B::dense_grad_b(gz.clone()));
                }
                if let (Some(node), Some(w)) = (node_x, w) {
                    grads.register::<B>(node.id, B::dense_grad_x(gz, w));
                }
            }
        }

        let (x_tracked, w_tracked) = (x.is_tracked(), w.is_tracked());
        let (xp, x_node) = x.into_parts();
        let (wp, w_node) = w.into_parts();
        let (bp, b_node) = b.into_parts();
        match Dense
            .prepare::<C>([x_node, w_node, b_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let y = B::dense(xp.clone(), wp.clone(), bp, tanh);
                let state = (
                    w_tracked.then_some(xp),
                    x_tracked.then_some(wp),
                    y.clone(),
                    tanh,
                );
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::dense(xp, wp, bp, tanh)),
        }
    }

    fn tanh_backward(_y: FloatTensor<Self>, _gy: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("the layer's backward pass runs on the inner backend")
    }

    fn dense_grad_w(_x: FloatTensor<Self>, _gz: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("the layer's backward pass runs on the inner backend")
    }

    fn dense_grad_x(_gz: FloatTensor<Self>, _w: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("the layer's backward pass runs on the inner backend")
    }

    fn dense_grad_b(_gz: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("the layer's backward pass runs on the inner backend")
    }
}

/// tanh of every value, in place: within 1e-6 relative (a few ulp) of the exact value, NaN
/// kept, written so that the compiler vectorizes it (no calls into libm). On x86-64 CPUs with
/// AVX2 and FMA it runs 8 lanes wide with P and Q's Horner steps as fused multiply-adds
/// ([`tanh_f32_fma`]: as accurate as [`tanh_f32`], a third fewer operations); elsewhere
/// (SSE2, the browser) [`tanh_f32`] 4 lanes wide.
pub fn tanh_in_place(v: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { tanh_in_place_avx2(v) };
        return;
    }
    for x in v.iter_mut() {
        *x = tanh_f32(*x);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn tanh_in_place_avx2(v: &mut [f32]) {
    for x in v.iter_mut() {
        *x = tanh_f32_fma(*x);
    }
}

/// `tanh(v + bias)` of every row of `v` (rows `bias.len()` wide), in place: the bias add and
/// the tanh in one pass (the same bits as adding first and calling [`tanh_in_place`]).
pub fn bias_tanh_in_place(v: &mut [f32], bias: &[f32]) {
    let o = bias.len();
    if o == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { bias_tanh_in_place_avx2(v, bias) };
        return;
    }
    for row in v.chunks_exact_mut(o) {
        for (x, b) in row.iter_mut().zip(bias) {
            *x = tanh_f32(*x + b);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn bias_tanh_in_place_avx2(v: &mut [f32], bias: &[f32]) {
    for row in v.chunks_exact_mut(bias.len()) {
        for (x, b) in row.iter_mut().zip(bias) {
            *x = tanh_f32_fma(*x + b);
        }
    }
}

/// e^t for t in [−87, 88] (normal results), within a few ulp, branch-free and without libm
/// calls, so that loops over it vectorize: e^t = 2^k · e^r with k = round(t·log₂e), |r| ≤ ln2/2,
/// e^r to r⁷. k is found by the 1.5·2²³ trick (it sits in the low mantissa bits of `y`), so 2^k
/// is built from bits without a float-to-int conversion (which would not vectorize).
#[inline(always)]
pub(crate) fn exp_in_range(t: f32) -> f32 {
    let y = t * std::f32::consts::LOG2_E + 12_582_912.0;
    let kf = y - 12_582_912.0;
    let scale = f32::from_bits(y.to_bits().wrapping_sub(0x4B40_0000).wrapping_add(127) << 23);
    let r = (t - kf * 0.693_145_75) - kf * 1.428_606_8e-6;
    let er = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    er * scale
}

/// e^x for x ≤ 0 (shifted logits and log-probabilities), 0 below −87 (so e^{−1e8 − max} and
/// e^{−∞} are 0), to a couple of ulp; branch-free and free of libm calls ([`exp_in_range`]), so
/// that the compiler vectorizes it.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f32) -> f32 {
    let e = exp_in_range(if x < -87.0 { -87.0 } else { x });
    if x < -87.0 { 0.0 } else { e }
}

/// tanh(x) as a rational function, `x·P(x²)/Q(x²)` with P and Q of degree 4 and
/// P(0) = Q(0) = 1 (tiny x come out exactly), fitted to the largest relative error on [0, 9]
/// by `scripts/fit-tanh.py` (3.4e-7 in f32 as evaluated here); 1 beyond 9, where tanh is 1 in
/// f32. All coefficients are positive, so Horner's rule cancels nothing. About half the
/// operations of `1 − 2/(e^{2|x|} + 1)` with its own exp, and one division as there. A NaN
/// runs through the arithmetic (comparisons, not `f32::min`, which drops it) instead of a
/// select on `x.is_nan()` (LLVM made that a masked store, slow on this CPU).
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    tanh_rational::<false>(x)
}

/// [`tanh_f32`] with its Horner steps as fused multiply-adds (one rounding each instead of
/// two): what the AVX2 + FMA kernels compute. Off such CPUs `mul_add` is a libm call, so the
/// kernels there take [`tanh_f32`].
#[inline(always)]
pub fn tanh_f32_fma(x: f32) -> f32 {
    tanh_rational::<true>(x)
}

#[inline(always)]
fn tanh_rational<const FMA: bool>(x: f32) -> f32 {
    const P: [f32; 5] = [
        1.0,
        1.338_396_4e-1,
        3.498_979_4e-3,
        2.066_113_1e-5,
        1.341_994e-8,
    ];
    const Q: [f32; 5] = [
        1.0,
        4.671_728_6e-1,
        2.589_013_4e-2,
        3.291_017e-4,
        7.804_713e-7,
    ];
    // a·b + c, fused or not.
    let mad = |a: f32, b: f32, c: f32| if FMA { a.mul_add(b, c) } else { a * b + c };
    let a = x.abs();
    let c = if a > 9.0 { 9.0 } else { a };
    let s = c * c;
    let p = mad(s, mad(s, mad(s, mad(s, P[4], P[3]), P[2]), P[1]), P[0]);
    let q = mad(s, mad(s, mad(s, mad(s, Q[4], Q[3]), Q[2]), Q[1]), Q[0]);
    let r = c * p / q;
    let y = if a > 9.0 || r > 1.0 { 1.0 } else { r };
    f32::from_bits(y.to_bits() | (x.to_bits() & 0x8000_0000))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::fused::vals;

    #[test]
    fn tanh_is_within_a_few_ulp_of_the_f64_reference() {
        let mut worst: f64 = 0.0;
        let mut at = 0.0;
        let mut check = |x: f32| {
            let want = (x as f64).tanh();
            let got = tanh_f32(x) as f64;
            let fused = tanh_f32_fma(x) as f64;
            let rel_fused = (fused - want).abs() / want.abs().max(1e-30);
            assert!(rel_fused < 1e-6, "fused: tanh({x}) = {fused} vs {want}");
            assert!(fused.abs() <= 1.0, "fused: tanh({x}) = {fused}");
            let rel = (got - want).abs() / want.abs().max(1e-30);
            if rel > worst {
                worst = rel;
                at = x;
            }
            assert!(got.abs() <= 1.0, "tanh({x}) = {got}");
        };
        for i in -2_000_000..=2_000_000 {
            check(i as f32 * 1e-5); // [-20, 20]
        }
        for e in -40..=2 {
            for m in 1..100 {
                let x = m as f32 * 10f32.powi(e);
                check(x);
                check(-x);
            }
        }
        eprintln!("worst relative error {worst:e} at x = {at}");
        assert!(worst < 1e-6, "worst relative error {worst:e} at x = {at}");
        for f in [tanh_f32 as fn(f32) -> f32, tanh_f32_fma, tanh_in_one] {
            assert_eq!(f(0.0), 0.0);
            assert!(f(-0.0).is_sign_negative());
            assert_eq!(f(f32::INFINITY), 1.0);
            assert_eq!(f(f32::NEG_INFINITY), -1.0);
            assert!(f(f32::NAN).is_nan());
            assert!(f(-f32::NAN).is_nan());
        }
    }

    /// One value through the slice kernel (the path the layers take on this CPU).
    fn tanh_in_one(x: f32) -> f32 {
        let mut v = [x];
        tanh_in_place(&mut v);
        v[0]
    }

    /// What the slice kernels compute on this CPU, value by value.
    fn kernel_scalar() -> fn(f32) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() {
            return tanh_f32_fma;
        }
        tanh_f32
    }

    /// The slice kernel (AVX2 + FMA where the CPU has them) gives its scalar function's bits
    /// (`tanh_f32_fma` there, `tanh_f32` elsewhere; both checked against f64 above).
    #[test]
    fn tanh_in_place_equals_the_scalar_function() {
        let xs: Vec<f32> = (-50_000..50_000).map(|i| i as f32 * 3.7e-4).collect();
        let mut v = xs.clone();
        tanh_in_place(&mut v);
        let scalar = kernel_scalar();
        for (x, y) in xs.iter().zip(&v) {
            assert_eq!(scalar(*x).to_bits(), y.to_bits(), "x = {x}");
        }
    }

    /// The layer on host rows, few (the small-rows kernel where the CPU has AVX2 + FMA) and
    /// many (the GEMM), against the product and tanh in f64.
    #[test]
    fn dense_rows_matches_the_f64_layer() {
        for (rows, i, o) in [
            (1, 4, 64),
            (8, 64, 64),
            (31, 64, 128),
            (8, 64, 2),
            (40, 64, 64),
        ] {
            let xs: Vec<f32> = (0..rows * i)
                .map(|v| ((v * 37 % 23) as f32 - 11.0) * 0.09)
                .collect();
            let ws: Vec<f32> = (0..i * o)
                .map(|v| ((v * 53 % 29) as f32 - 14.0) * 0.011)
                .collect();
            let bias: Vec<f32> = (0..o).map(|v| (v % 7) as f32 * 0.05 - 0.15).collect();
            for tanh in [false, true] {
                let got = dense_rows(&xs, rows, i, &ws, &bias, tanh);
                for r in 0..rows {
                    for c in 0..o {
                        let z: f64 = bias[c] as f64
                            + (0..i)
                                .map(|k| xs[r * i + k] as f64 * ws[k * o + c] as f64)
                                .sum::<f64>();
                        let want = if tanh { z.tanh() } else { z };
                        let g = got[r * o + c] as f64;
                        assert!(
                            (g - want).abs() <= 1e-5 * (1.0 + want.abs()),
                            "{rows}×{i}·{i}×{o}, tanh {tanh}, ({r}, {c}): {g} vs {want}"
                        );
                    }
                }
            }
        }
    }

    /// The fused bias + tanh pass against adding the bias and calling the kernels' scalar tanh.
    #[test]
    fn bias_tanh_equals_adding_then_the_scalar_function() {
        let o = 7;
        let bias: Vec<f32> = (0..o).map(|j| j as f32 * 0.9 - 3.0).collect();
        let xs: Vec<f32> = (-7_000..7_000).map(|i| i as f32 * 1.3e-3).collect();
        let mut v = xs.clone();
        bias_tanh_in_place(&mut v, &bias);
        for (k, (x, y)) in xs.iter().zip(&v).enumerate() {
            let want = kernel_scalar()(x + bias[k % o]);
            assert_eq!(want.to_bits(), y.to_bits(), "x = {x}, column {}", k % o);
        }
    }

    fn t2(v: &[f32], rows: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, v.len() / rows]), device)
    }

    /// Forward values and all three gradients against burn's composed layer (matmul, add,
    /// tanh) through a loss that weighs every output differently.
    #[test]
    fn dense_matches_the_composed_layer_and_its_gradients() {
        let device = Device::flex().autodiff();
        let lcg = |n: usize, seed: u32| -> Vec<f32> {
            let mut s = seed;
            (0..n)
                .map(|_| {
                    s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
                })
                .collect()
        };
        // A tiny layer, one the size of the MLPs' (GEMM blocks), and that one fed a transposed
        // view (not contiguous: the fused kernels hand it to burn's own matmul).
        for (b, i, o, view) in [(5, 4, 3, false), (37, 19, 64, false), (37, 19, 64, true)] {
            let (xv, wv, bv, cv) = (lcg(b * i, 1), lcg(i * o, 2), lcg(o, 3), lcg(b * o, 4));
            for tanh in [true, false] {
                let run = |fused: bool| {
                    // The leaf is x, or xᵀ stored [I, B] when `view`.
                    let leaf = if view {
                        t2(&xv, i, &device)
                    } else {
                        t2(&xv, b, &device)
                    }
                    .require_grad();
                    let x = if view {
                        leaf.clone().transpose()
                    } else {
                        leaf.clone()
                    };
                    let w = t2(&wv, i, &device).require_grad();
                    let bias = Tensor::<1>::from_data(TensorData::new(bv.clone(), [o]), &device)
                        .require_grad();
                    let y = if fused {
                        dense(x, w.clone(), bias.clone(), tanh)
                    } else {
                        let z = x.matmul(w.clone()) + bias.clone().unsqueeze_dim(0);
                        if tanh { z.tanh() } else { z }
                    };
                    let yv = vals(y.clone().detach());
                    let loss = (y * t2(&cv, b, &device)).sum();
                    let g = loss.backward();
                    (
                        yv,
                        vals(leaf.grad(&g).unwrap()),
                        vals(w.grad(&g).unwrap()),
                        vals(bias.grad(&g).unwrap()),
                    )
                };
                let (want, got) = (run(false), run(true));
                let close = |a: &[f32], c: &[f32], what: &str| {
                    assert_eq!(a.len(), c.len());
                    for (p, q) in a.iter().zip(c) {
                        assert!(
                            (p - q).abs() < 1e-5 * (1.0 + p.abs()),
                            "{what} ({b}×{i}→{o}, view {view}, tanh {tanh}): {p} vs {q}"
                        );
                    }
                };
                close(&want.0, &got.0, "y");
                close(&want.1, &got.1, "dx");
                close(&want.2, &got.2, "dW");
                close(&want.3, &got.3, "db");
            }
        }
    }

    /// By hand: x = [1, 2], W = [[1, 0], [0, −1]], b = [0.5, 0.5] → z = [1.5, −1.5].
    #[test]
    fn dense_by_hand_on_the_plain_device() {
        let device = Device::flex();
        let x = t2(&[1.0, 2.0], 1, &device);
        let w = t2(&[1.0, 0.0, 0.0, -1.0], 2, &device);
        let b = Tensor::<1>::from_data(TensorData::new(vec![0.5f32, 0.5], [2]), &device);
        let y = vals(dense(x.clone(), w.clone(), b.clone(), false));
        assert_eq!(y, vec![1.5, -1.5]);
        let y = vals(dense(x, w, b, true));
        assert!((y[0] - 1.5f32.tanh()).abs() < 1e-7 && (y[1] + 1.5f32.tanh()).abs() < 1e-7);
    }
}
