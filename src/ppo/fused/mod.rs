//! pgae's fused operations: each is one burn operation where burn would compose several,
//! written for the networks' hot paths, and each follows one pattern:
//!
//! 1. a backend-extension trait (`#[backend_extension(Flex, Autodiff)]`) declaring the
//!    forward operation and the pieces its backward pass needs;
//! 2. its Flex implementation, on the tensors' f32 storage ([`host_f32`], [`flex_f32`]);
//! 3. its Autodiff implementation: a `Backward` node that computes the inputs' gradients from
//!    what the forward pass saved, so the gradients reach burn's `GradientsParams` as before;
//! 4. the same operation composed from burn's own operations (`*_composed`): the reference
//!    the tests compare values and gradients against, and what `benches/update.rs` times
//!    beside it;
//! 5. a public function that takes burn tensors and picks the fused path where the device
//!    runs on Flex ([`is_flex`]), else the composed one (`--device ndarray`, `--device wgpu`).
//!
//! The operations: [`dense`] (act(xW + b), the vectorized tanh), [`gaussian`] (the Gaussian
//! head's log-density), [`loss`] (the PPO loss and its statistics in one node), [`masked`]
//! (native: the gridnet's masked multi-discrete log-prob and entropy), and [`adam`]
//! (FusedAdam: burn's `Optimizer` trait and `AdamState`, one pass per tensor).

/// A loop compiled twice: as written (SSE2 on x86-64, the crate's baseline) and with AVX2 and
/// FMA enabled, the latter taken where the CPU has both (checked once per process by std).
/// Elementwise IEEE arithmetic gives the same bits at any vector width, and Rust never
/// contracts `a * b + c` into an FMA on its own, so both copies compute the same values; the
/// wide one just runs 8 lanes at a time. `avx2_kernel! { fn name(args) -> ret { body } }`
/// defines `name` with that signature (no generics; elided lifetimes only); the submodules
/// below see the macro by its textual scope.
macro_rules! avx2_kernel {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn imp($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                fn wide($($arg: $ty),*) $(-> $ret)? {
                    imp($($arg),*)
                }
                if $crate::ppo::fused::has_avx2_fma() {
                    // SAFETY: the CPU has AVX2 and FMA (checked just above).
                    return unsafe { wide($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}

/// Whether this CPU takes the AVX2 + FMA kernels ([`avx2_kernel!`]'s and the tanh's; std
/// caches the answer).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

pub mod adam;
#[cfg(not(target_arch = "wasm32"))]
pub mod categorical;
#[cfg(not(target_arch = "wasm32"))]
pub mod conv;
pub mod dense;
pub mod gaussian;
pub mod loss;
#[cfg(not(target_arch = "wasm32"))]
pub mod masked;

use burn::prelude::*;
use burn::tensor::DType;

/// Whether a device (autodiff or not) runs on Flex, where pgae's fused operations are; on
/// any other device (`--device ndarray`, a future GPU device) they fall back to burn's own
/// composed operations.
pub fn is_flex(device: &Device) -> bool {
    matches!(
        device.clone().inner().as_dispatch(),
        burn::backend::DispatchDevice::Flex(_)
    )
}

/// Tells glibc's malloc to keep freed memory for reuse (Linux with glibc; elsewhere nothing).
/// Its defaults give every block over the mmap threshold fresh pages and hand the heap's top
/// back above twice that, so the gridnet's multi-megabyte tensors (a minibatch's activations,
/// im2col tiles, gradients) were faulted in and zeroed by the kernel again on every minibatch.
/// Sets `M_MMAP_THRESHOLD` to 32 MiB (glibc's largest) and `M_TRIM_THRESHOLD` to 1 GiB: a
/// process keeps up to that much freed memory. Measured (`examples/gridnet_update`, 8×8, one
/// thread, alternating): 0.33–0.41 → 0.26–0.30 ms per sample; PyTorch's update is the same
/// under both settings. The `pgae` binary and `examples/gridnet_update` call it first thing; a library
/// user (the Python module) keeps the host's settings.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes two of malloc's thresholds; no thread allocates yet.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// One row's log-softmax into `out`, as burn's (shift by the row's maximum first; the
/// exponentials and the logarithm without libm calls).
#[inline]
pub(crate) fn log_softmax_row(h: &[f32], out: &mut [f32]) {
    let m = h.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    let s: f32 = h.iter().map(|&x| dense::exp_nonpositive(x - m)).sum();
    let lse = m + ln_positive(s);
    for (o, &x) in out.iter_mut().zip(h) {
        *o = x - lse;
    }
}

avx2_kernel! {
    #[cfg(not(target_arch = "wasm32"))]
    /// Every row's log-softmax (rows `n` wide) into `out`: [`log_softmax_row`]'s bits, row by
    /// row; rows of two (a two-action head, CartPole's) in one loop across the rows, which
    /// vectorizes (row by row, two-wide rows were 3 % of a CartPole run).
    pub(crate) fn log_softmax_rows(h: &[f32], n: usize, out: &mut [f32]) {
        if n == 2 {
            for (o, r) in out.chunks_exact_mut(2).zip(h.chunks_exact(2)) {
                let (a, b) = (r[0], r[1]);
                let m = f32::NEG_INFINITY.max(a).max(b);
                let s = dense::exp_nonpositive(a - m) + dense::exp_nonpositive(b - m);
                let lse = m + ln_positive(s);
                o[0] = a - lse;
                o[1] = b - lse;
            }
            return;
        }
        for (row, o) in h.chunks_exact(n.max(1)).zip(out.chunks_exact_mut(n.max(1))) {
            log_softmax_row(row, o);
        }
    }
}

/// ln x for a positive normal x (and x itself for +∞ and NaN), within 2 ulp, branch-free and
/// without libm calls, so that loops over it vectorize. Cephes' `logf` (S. Moshier): x = 2^e·f
/// with f in [√½, √2), u = f − 1 (exact), ln f = u − u²/2 + u³·P(u) with P of degree 8, and
/// e·ln 2 in two parts. Zero, negative and subnormal x are outside its domain (the
/// log-softmax's sums are ≥ 1).
#[inline(always)]
pub(crate) fn ln_positive(x: f32) -> f32 {
    const P: [f32; 9] = [
        7.037_683_6e-2,
        -1.151_461e-1,
        1.167_699_9e-1,
        -1.242_014_1e-1,
        1.424_932_3e-1,
        -1.666_805_8e-1,
        2.000_071_5e-1,
        -2.499_999_4e-1,
        3.333_333e-1,
    ];
    let bits = x.to_bits();
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
    let big = m > std::f32::consts::SQRT_2;
    let u = if big { m * 0.5 - 1.0 } else { m - 1.0 };
    let e = (((bits >> 23) & 0xff) as i32 - 127 + big as i32) as f32;
    let z = u * u;
    let mut p = P[0];
    for c in &P[1..] {
        p = p * u + c;
    }
    let y = u * z * p + e * -2.121_944_4e-4 - 0.5 * z;
    let r = (u + y) + e * 0.693_359_4;
    // +∞ and NaN (the comparison is false for both) pass through.
    if x < f32::INFINITY { r } else { x }
}

/// A contiguous f32 Flex tensor's values, if it is one.
pub(crate) fn f32s(t: &burn_flex::FlexTensor) -> Option<&[f32]> {
    (t.dtype() == DType::F32)
        .then(|| t.as_slice::<f32>())
        .flatten()
}

/// A Flex tensor's values as f32 (borrowed when it is a contiguous f32 tensor).
pub(crate) fn host_f32(t: &burn_flex::FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match f32s(t) {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => std::borrow::Cow::Owned(
            t.clone()
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .expect("f32 values"),
        ),
    }
}

/// A Flex tensor of `shape` holding `v`.
pub(crate) fn flex_f32(v: Vec<f32>, shape: Vec<usize>) -> burn_flex::FlexTensor {
    burn_flex::FlexTensor::from_data(TensorData::new(v, shape))
}

/// An f32 Flex tensor whose storage is exactly its values in order (what `storage_mut`
/// hands out): copied into such a tensor when it is a view.
pub(crate) fn whole_f32(t: burn_flex::FlexTensor) -> burn_flex::FlexTensor {
    let whole = matches!(t.layout().contiguous_offsets(), Some((0, end)) if end == t.storage::<f32>().len());
    if whole { t } else { t.to_contiguous() }
}

/// A read-only strided matrix: element (i, j) at `i·rs + j·cs`.
#[cfg(not(target_arch = "wasm32"))]
#[derive(Clone, Copy)]
pub(crate) struct Mat<'a> {
    pub(crate) v: &'a [f32],
    pub(crate) rs: usize,
    pub(crate) cs: usize,
}

#[cfg(not(target_arch = "wasm32"))]
impl<'a> Mat<'a> {
    /// Row-major `cols` wide.
    pub(crate) fn rows(v: &'a [f32], cols: usize) -> Self {
        Self { v, rs: cols, cs: 1 }
    }
    /// The transpose of a row-major matrix `cols` wide.
    pub(crate) fn t(v: &'a [f32], cols: usize) -> Self {
        Self { v, rs: 1, cs: cols }
    }
}

/// `dst [m × n]` (row-major) `= a [m × k] · b [k × n]`, plus `dst` when `accumulate`; one
/// thread (the callers split the work). The fused dense layer and convolutions call it on
/// their own `Vec`s, which become tensors without a copy ([`flex_f32`]); burn-flex's matmul
/// output (`FlexTensor::empty`) is a `Vec<u8>` that `Bytes` copies once more to align it.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) fn gemm(
    dst: &mut [f32],
    m: usize,
    n: usize,
    k: usize,
    a: Mat,
    b: Mat,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(dst.len() >= m * n, "gemm: destination too small");
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    // SAFETY: dst holds m·n values (asserted above) and is exclusive.
    unsafe { gemm_into(dst.as_mut_ptr(), m, n, k, a, b, accumulate) }
}

/// `a [m × k] · b [k × n]` as a new row-major Vec, without zeroing it first (the GEMM writes
/// every value; the zeroing was 1.6 % of a CartPole update).
#[cfg(not(target_arch = "wasm32"))]
pub(crate) fn gemm_new(m: usize, n: usize, k: usize, a: Mat, b: Mat) -> Vec<f32> {
    if m == 0 || n == 0 || k == 0 {
        return vec![0.0; m * n];
    }
    let mut out = Vec::with_capacity(m * n);
    // SAFETY: the capacity is m·n; with `accumulate` false the GEMM reads none of it and
    // writes all of it (dst = a·b), so every value is initialized before `set_len`.
    unsafe {
        gemm_into(out.as_mut_ptr(), m, n, k, a, b, false);
        out.set_len(m * n);
    }
    out
}

/// The GEMM on a raw destination of `m × n` row-major values (m, n, k > 0).
///
/// # Safety
/// `dst` must be valid for `m·n` writes (and reads when `accumulate`) and not aliased.
#[cfg(not(target_arch = "wasm32"))]
unsafe fn gemm_into(dst: *mut f32, m: usize, n: usize, k: usize, a: Mat, b: Mat, accumulate: bool) {
    assert!(
        (m - 1) * a.rs + (k - 1) * a.cs < a.v.len(),
        "gemm: lhs out of bounds"
    );
    assert!(
        (k - 1) * b.rs + (n - 1) * b.cs < b.v.len(),
        "gemm: rhs out of bounds"
    );
    // SAFETY: the asserts above keep every index of a and b inside their slices; the
    // caller vouches for dst.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            accumulate,
            a.v.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.v.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// A tensor's values as f32 (the tests of the fused operations read their results with it).
#[cfg(test)]
pub(crate) fn vals<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ln_positive` against f64's ln over every binade of the normal floats, and at 1, the
    /// log-softmax sums' range ([1, n]) densely; +∞ and NaN pass through.
    #[test]
    fn ln_positive_is_within_two_ulp_of_the_f64_reference() {
        let check = |x: f32| {
            let want = (x as f64).ln();
            let got = ln_positive(x);
            // In units of the last place of the f32 result (the absolute error near ln = 0).
            let ulp = (want.abs() as f32).max(f32::MIN_POSITIVE);
            let ulp = (f32::from_bits(ulp.to_bits() + 1) - ulp) as f64;
            let err = (got as f64 - want).abs() / ulp;
            assert!(err <= 2.0, "ln({x}) = {got}, want {want}: {err} ulp");
        };
        for i in 0..2_000_000 {
            check(1.0 + i as f32 * 5e-6); // [1, 11]
        }
        for e in -126..=127 {
            // Either side of √2, where the reduction switches.
            let r2 = std::f32::consts::SQRT_2;
            let (below, above) = (
                f32::from_bits(r2.to_bits() - 1),
                f32::from_bits(r2.to_bits() + 1),
            );
            for m in [1.0f32, 1.1, 1.25, below, r2, above, 1.5, 1.75, 1.999_999_9] {
                check(m * 2f32.powi(e));
            }
        }
        assert_eq!(ln_positive(1.0), 0.0);
        assert_eq!(ln_positive(f32::INFINITY), f32::INFINITY);
        assert!(ln_positive(f32::NAN).is_nan());
    }

    /// Rows of two through the loop across rows give `log_softmax_row`'s bits (what acting
    /// uses), other widths too, with large and infinite-free logits.
    #[test]
    fn log_softmax_rows_equals_the_row_function() {
        for n in [1usize, 2, 3, 7] {
            let h: Vec<f32> = (0..n * 301)
                .map(|i| ((i * 7919 % 1000) as f32 - 500.0) * 0.07)
                .collect();
            let mut rows = vec![0f32; h.len()];
            log_softmax_rows(&h, n, &mut rows);
            let mut want = vec![0f32; n];
            for (r, got) in h.chunks_exact(n).zip(rows.chunks_exact(n)) {
                log_softmax_row(r, &mut want);
                assert_eq!(
                    want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "row {r:?}"
                );
            }
        }
    }
}
