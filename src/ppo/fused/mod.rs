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
/// exponentials without libm calls).
#[inline]
pub(crate) fn log_softmax_row(h: &[f32], out: &mut [f32]) {
    let m = h.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    let s: f32 = h.iter().map(|&x| dense::exp_nonpositive(x - m)).sum();
    let lse = m + s.ln();
    for (o, &x) in out.iter_mut().zip(h) {
        *o = x - lse;
    }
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
