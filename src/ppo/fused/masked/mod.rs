//! The gridnet's masked multi-discrete head, log π(a|s) and its entropy, as one burn
//! operation with its own backward pass on Flex (as `ppo::fused::dense`). The composed form
//! (`gridnet::masked_log_prob_entropy_composed`: a mask fill, then per component a slice,
//! log-softmax, gather, exp and sums, each a node of burn's autodiff graph) passes over the
//! `[B, cells, 78]` logits about fifteen times forward and as often backward; this passes once
//! each way. Same semantics: masked logits count as −1e8 (gym-microrts' `CategoricalMasked`),
//! a component with nothing valid is uniform (its log-prob a constant, no gradient), masked
//! values add nothing to the entropy and get no gradient.

use super::dense::exp_nonpositive;
use super::{flex_f32, host_f32};
use crate::env::microrts_space::{ACTION_COMPONENTS, MASK_DIM};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{
    Autodiff, Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::prelude::*;

/// The value a masked logit stands for.
const MASKED: f32 = -1e8;

/// The fused head (Flex only).
#[backend_extension(Flex, Autodiff)]
pub trait MaskedHeadOps: Backend {
    /// `[2, B]`: log π(a|s) summed over cells and components, then the masked entropy summed
    /// likewise. `logits`, `mask` (1 valid, 0 not) `[B, C, 78]`; `actions` `[B, C, 7]`
    /// (component values, as floats).
    fn masked_head(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// d/d logits `[B, C, 78]` of Σ_b grad[0, b]·log π_b + grad[1, b]·H_b.
    fn masked_head_backward(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// Lanes per vector: the head works on 8-float groups (AVX2's width). Each cell is copied
/// into a padded layout, its softmaxes computed group by group with selects instead of
/// branches (random masks made the branchy form mispredict about every other value), and its
/// gradient copied back.
const LANES: usize = 8;

/// Where each component starts in a padded cell (in floats, a multiple of [`LANES`]) and how
/// many floats it spans there: every component begins a new group of 8, so that its
/// reductions are lane-wise over whole groups (6, 4, 4, 4, 4, 7 → one group each, 49 → 7).
const PADDED_AT: [(usize, usize); 7] = padded_layout();
/// Floats in a padded cell (13 groups of 8 for 78 logits).
const PADDED: usize = PADDED_AT[6].0 + PADDED_AT[6].1;

const fn padded_layout() -> [(usize, usize); 7] {
    let mut out = [(0, 0); 7];
    let (mut k, mut at) = (0, 0);
    while k < 7 {
        let span = ACTION_COMPONENTS[k].div_ceil(LANES) * LANES;
        out[k] = (at, span);
        at += span;
        k += 1;
    }
    out
}

/// What a padded lane stands for when its value is masked: −1e8 in a component's lanes,
/// −∞ in the padding (so that padding is no part of any max, sum or softmax).
const MASKED_OR_PAD: [f32; PADDED] = {
    let mut out = [f32::NEG_INFINITY; PADDED];
    let mut k = 0;
    while k < 7 {
        let mut i = 0;
        while i < ACTION_COMPONENTS[k] {
            out[PADDED_AT[k].0 + i] = MASKED;
            i += 1;
        }
        k += 1;
    }
    out
};

/// The largest of `x` (a whole number of groups): lane-wise over the groups, then a tree.
#[inline(always)]
fn group_max(x: &[f32]) -> f32 {
    let mut acc = [f32::NEG_INFINITY; LANES];
    for g in x.chunks_exact(LANES) {
        for i in 0..LANES {
            acc[i] = if g[i] > acc[i] { g[i] } else { acc[i] };
        }
    }
    let mut w = LANES / 2;
    while w > 0 {
        for i in 0..w {
            acc[i] = if acc[i + w] > acc[i] {
                acc[i + w]
            } else {
                acc[i]
            };
        }
        w /= 2;
    }
    acc[0]
}

/// The sum of `x` (a whole number of groups), in a fixed order: lane-wise, then a tree.
#[inline(always)]
fn group_sum(x: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    for g in x.chunks_exact(LANES) {
        for i in 0..LANES {
            acc[i] += g[i];
        }
    }
    let mut w = LANES / 2;
    while w > 0 {
        for i in 0..w {
            acc[i] += acc[i + w];
        }
        w /= 2;
    }
    acc[0]
}

/// One cell's softmaxes, padded: per lane the logit as the head sees it (`x`: −1e8 where
/// masked, −∞ in padding), whether it is valid (`v`: 1 or 0), its log-softmax within its
/// component (`lp`) and probability (`p`, 0 where masked).
struct Cell {
    v: [f32; PADDED],
    lp: [f32; PADDED],
    p: [f32; PADDED],
}

impl Cell {
    #[inline(always)]
    fn new() -> Self {
        Cell {
            v: [0.0; PADDED],
            lp: [0.0; PADDED],
            p: [0.0; PADDED],
        }
    }

    /// Fills the cell from its 78 logits and mask values. A component with nothing valid
    /// comes out uniform over its values (every logit −1e8), as `CategoricalMasked` has it.
    #[inline(always)]
    fn softmax(&mut self, l: &[f32], m: &[f32]) {
        let mut x = MASKED_OR_PAD;
        self.v = [0.0; PADDED];
        let mut off = 0;
        for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
            let at = PADDED_AT[k].0;
            x[at..at + n].copy_from_slice(&l[off..off + n]);
            self.v[at..at + n].copy_from_slice(&m[off..off + n]);
            off += n;
        }
        for i in 0..PADDED {
            self.v[i] = if self.v[i] > 0.5 { 1.0 } else { 0.0 };
            x[i] = if self.v[i] > 0.5 {
                x[i]
            } else {
                MASKED_OR_PAD[i]
            };
        }
        for (at, span) in PADDED_AT {
            let xs = &x[at..at + span];
            let max = group_max(xs);
            let (lp, p) = (&mut self.lp[at..at + span], &mut self.p[at..at + span]);
            for i in 0..span {
                p[i] = exp_nonpositive(xs[i] - max);
            }
            let z = group_sum(p);
            let (log_z, inv_z) = (z.ln(), 1.0 / z);
            for i in 0..span {
                lp[i] = xs[i] - max - log_z;
                p[i] *= inv_z;
            }
        }
    }
}

/// Whether a cell's mask has no valid value.
#[inline(always)]
fn empty(m: &[f32]) -> bool {
    let mut acc = [0f32; LANES];
    let mut groups = m.chunks_exact(LANES);
    for g in &mut groups {
        for i in 0..LANES {
            acc[i] = if g[i] > acc[i] { g[i] } else { acc[i] };
        }
    }
    acc.iter().chain(groups.remainder()).all(|v| *v <= 0.5)
}

/// Rows (samples) per parallel task: enough work per task that the split pays.
const ROWS_PER_TASK: usize = 8;

/// Σ over the components of log(1/n): a cell's log π when nothing in it is valid.
fn uniform_cell_log_prob() -> f32 {
    ACTION_COMPONENTS
        .into_iter()
        .map(|n| -(n as f32).ln())
        .sum()
}

/// (log π, entropy) of one sample's cells: with AVX2 intrinsics on x86-64 CPUs that have it,
/// else the portable code (the same layout and formulas; the two agree to float rounding).
fn head_row(l: &[f32], m: &[f32], a: &[f32]) -> (f32, f32) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { avx2::head_row(l, m, a) };
    }
    head_row_lanes(l, m, a)
}

#[inline(always)]
fn head_row_lanes(l: &[f32], m: &[f32], a: &[f32]) -> (f32, f32) {
    let cells = l.len() / MASK_DIM;
    let uniform = uniform_cell_log_prob();
    let mut c = Cell::new();
    let mut logp = 0f32;
    let mut ent = [0f32; LANES];
    for cell in 0..cells {
        let (lc, mc) = (
            &l[cell * MASK_DIM..][..MASK_DIM],
            &m[cell * MASK_DIM..][..MASK_DIM],
        );
        let ac = &a[cell * 7..][..7];
        if empty(mc) {
            // No valid value (a cell without a unit of the player's, most of a map): every
            // component uniform, no entropy, no softmax to compute.
            logp += uniform;
            continue;
        }
        c.softmax(lc, mc);
        for (k, (at, _)) in PADDED_AT.into_iter().enumerate() {
            let chosen = ac[k] as usize;
            debug_assert!(
                chosen < ACTION_COMPONENTS[k],
                "action {chosen} of component {k}"
            );
            logp += c.lp[at + chosen];
        }
        // H = −Σ p log p over the valid values (lane-wise; masked and padding lanes add 0).
        for g in 0..PADDED / LANES {
            for i in 0..LANES {
                let j = g * LANES + i;
                ent[i] -= if c.v[j] > 0.5 { c.p[j] * c.lp[j] } else { 0.0 };
            }
        }
    }
    (logp, group_sum(&ent))
}

/// d/d logits of one sample's g_lp·log π + g_ent·H into `dl` (zeros where masked; AVX2 or
/// portable as [`head_row`]).
fn head_row_backward(l: &[f32], m: &[f32], a: &[f32], g_lp: f32, g_ent: f32, dl: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { avx2::head_row_backward(l, m, a, g_lp, g_ent, dl) };
    }
    head_row_backward_lanes(l, m, a, g_lp, g_ent, dl)
}

#[inline(always)]
fn head_row_backward_lanes(l: &[f32], m: &[f32], a: &[f32], g_lp: f32, g_ent: f32, dl: &mut [f32]) {
    let cells = l.len() / MASK_DIM;
    let mut c = Cell::new();
    let (mut q, mut d) = ([0f32; PADDED], [0f32; PADDED]);
    for cell in 0..cells {
        let (lc, mc) = (
            &l[cell * MASK_DIM..][..MASK_DIM],
            &m[cell * MASK_DIM..][..MASK_DIM],
        );
        let ac = &a[cell * 7..][..7];
        if empty(mc) {
            continue; // no gradient: every component's softmax is uniform over −1e8 logits
        }
        c.softmax(lc, mc);
        // H = −Σ p log p over the valid values; with S = Σ p (log p + 1):
        // dH/dl_j = −p_j (log p_j + 1 − S), d log p_a/dl_j = [j = a] − p_j (valid j only).
        for i in 0..PADDED {
            q[i] = if c.v[i] > 0.5 {
                c.p[i] * (c.lp[i] + 1.0)
            } else {
                0.0
            };
        }
        for (k, (at, span)) in PADDED_AT.into_iter().enumerate() {
            let s = group_sum(&q[at..at + span]);
            for i in at..at + span {
                let g = -g_lp * c.p[i] - g_ent * c.p[i] * (c.lp[i] + 1.0 - s);
                d[i] = if c.v[i] > 0.5 { g } else { 0.0 };
            }
            let chosen = at + ac[k] as usize;
            if c.v[chosen] > 0.5 {
                d[chosen] += g_lp;
            }
        }
        let dc = &mut dl[cell * MASK_DIM..][..MASK_DIM];
        let mut off = 0;
        for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
            let at = PADDED_AT[k].0;
            dc[off..off + n].copy_from_slice(&d[at..at + n]);
            off += n;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;

impl MaskedHeadOps for Flex {
    fn masked_head(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        use rayon::prelude::*;
        let b = logits.shape()[0];
        let (l, m, a) = (host_f32(&logits), host_f32(&mask), host_f32(&actions));
        let cells = l.len() / (b * MASK_DIM);
        // Rows are independent (no sum across them): the same numbers on any thread count.
        let rows: Vec<(f32, f32)> = (0..b)
            .into_par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|row| {
                let r = row * cells;
                head_row(
                    &l[r * MASK_DIM..(r + cells) * MASK_DIM],
                    &m[r * MASK_DIM..(r + cells) * MASK_DIM],
                    &a[r * 7..(r + cells) * 7],
                )
            })
            .collect();
        let mut out = vec![0f32; 2 * b];
        for (row, (logp, ent)) in rows.into_iter().enumerate() {
            out[row] = logp;
            out[b + row] = ent;
        }
        flex_f32(out, vec![2, b])
    }

    fn masked_head_backward(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        use rayon::prelude::*;
        let shape = logits.shape().to_vec();
        let b = shape[0];
        let (l, m, a, g) = (
            host_f32(&logits),
            host_f32(&mask),
            host_f32(&actions),
            host_f32(&grad),
        );
        let cells = l.len() / (b * MASK_DIM);
        let mut dl = vec![0f32; l.len()];
        dl.par_chunks_mut(cells * MASK_DIM)
            .with_min_len(ROWS_PER_TASK)
            .enumerate()
            .for_each(|(row, d)| {
                let r = row * cells;
                head_row_backward(
                    &l[r * MASK_DIM..(r + cells) * MASK_DIM],
                    &m[r * MASK_DIM..(r + cells) * MASK_DIM],
                    &a[r * 7..(r + cells) * 7],
                    g[row],
                    g[b + row],
                    d,
                );
            });
        flex_f32(dl, shape)
    }
}

impl<B: Backend + MaskedHeadOps, C: CheckpointStrategy> MaskedHeadOps for Autodiff<B, C> {
    fn masked_head(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Head;

        impl<B: Backend + MaskedHeadOps> Backward<B, 1> for Head {
            type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>);

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (logits, mask, actions) = ops.state;
                let [node] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                if let Some(node) = node {
                    let d = B::masked_head_backward(logits, mask, actions, grad);
                    grads.register::<B>(node.id, d);
                }
            }
        }

        let (l, node) = logits.into_parts();
        let (m, a) = (mask.into_primitive(), actions.into_primitive());
        match Head.prepare::<C>([node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::masked_head(l.clone(), m.clone(), a.clone());
                prep.finish((l, m, a), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::masked_head(l, m, a)),
        }
    }

    fn masked_head_backward(
        _logits: FloatTensor<Self>,
        _mask: FloatTensor<Self>,
        _actions: FloatTensor<Self>,
        _grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        unreachable!("the head's backward pass runs on the inner backend")
    }
}

/// (log π(a|s), masked entropy), each `[B]`, summed over cells and components (Flex devices;
/// see `gridnet::masked_log_prob_entropy`).
pub fn masked_head(
    logits: Tensor<3>,
    mask: Tensor<3>,
    actions: Tensor<3>,
) -> (Tensor<1>, Tensor<1>) {
    let b = logits.dims()[0];
    let out: Tensor<2> =
        Tensor::from_dispatch(<burn::backend::Dispatch as MaskedHeadOps>::masked_head(
            logits.into_dispatch(),
            mask.into_dispatch(),
            actions.into_dispatch(),
        ));
    (
        out.clone().slice([0..1, 0..b]).flatten::<1>(0, 1),
        out.slice([1..2, 0..b]).flatten::<1>(0, 1),
    )
}

#[cfg(test)]
mod tests {
    use crate::ppo::fused::vals;
    use crate::ppo::gridnet::{masked_log_prob_entropy, masked_log_prob_entropy_composed};
    use burn::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Values and the logits' gradient against burn's composed head, through a loss that
    /// weighs every sample's log-prob and entropy differently; cells with nothing valid,
    /// components with one valid value, and actions at masked values (the engine would drop
    /// them; the −1e8 logit gives them a huge negative log-prob) are all in the batch.
    #[test]
    fn fused_head_matches_the_composed_one_and_its_gradient() {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (b, cells) = (4, 6);
        let n = b * cells * 78;
        let logits: Vec<f32> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let mut mask: Vec<f32> = (0..n).map(|_| rng.random_bool(0.5) as u8 as f32).collect();
        mask[..78].fill(0.0); // env 0, cell 0: no unit
        mask[78..84].fill(0.0);
        mask[78 + 2] = 1.0; // env 0, cell 1: one valid action type
        let mut actions: Vec<i32> = Vec::with_capacity(b * cells * 7);
        for cell in 0..b * cells {
            let mut off = 0;
            for n in super::ACTION_COMPONENTS {
                let valid: Vec<usize> =
                    (0..n).filter(|i| mask[cell * 78 + off + i] > 0.5).collect();
                // Mostly a valid value; sometimes a masked one.
                let a = if valid.is_empty() || rng.random_bool(0.1) {
                    rng.random_range(0..n)
                } else {
                    valid[rng.random_range(0..valid.len())]
                };
                actions.push(a as i32);
                off += n;
            }
        }
        let weights: Vec<f32> = (0..2 * b).map(|_| rng.random_range(-1.0..1.0)).collect();
        let run = |fused: bool| {
            let l =
                Tensor::<3>::from_data(TensorData::new(logits.clone(), [b, cells, 78]), &device)
                    .require_grad();
            let m = Tensor::<3>::from_data(TensorData::new(mask.clone(), [b, cells, 78]), &device);
            let a = Tensor::<3, Int>::from_data(
                TensorData::new(actions.clone(), [b, cells, 7]),
                &device,
            );
            let (lp, ent) = if fused {
                masked_log_prob_entropy(l.clone(), m, a)
            } else {
                masked_log_prob_entropy_composed(l.clone(), m, a)
            };
            let (lpv, entv) = (vals(lp.clone().detach()), vals(ent.clone().detach()));
            let w = |r: std::ops::Range<usize>| {
                Tensor::<1>::from_data(TensorData::new(weights[r].to_vec(), [b]), &device)
            };
            let loss = (lp * w(0..b)).sum() + (ent * w(b..2 * b)).sum();
            let g = loss.backward();
            (lpv, entv, vals(l.grad(&g).unwrap()))
        };
        let (want, got) = (run(false), run(true));
        for (what, w, g, tol) in [
            ("log-prob", &want.0, &got.0, 2e-3f32),
            ("entropy", &want.1, &got.1, 1e-4),
            ("d logits", &want.2, &got.2, 1e-5),
        ] {
            assert_eq!(w.len(), g.len());
            for (i, (p, q)) in w.iter().zip(g).enumerate() {
                // Log-probs of masked actions are about −1e8: compare those relatively.
                let scale = p.abs().max(1.0);
                assert!((p - q).abs() <= tol * scale, "{what}[{i}]: {p} vs {q}");
            }
        }
        assert!(
            want.0.iter().any(|x| *x < -1e7),
            "a masked action is in the batch"
        );
        assert!(got.2.iter().any(|x| *x != 0.0));
        // Masked values get no gradient.
        for (i, d) in got.2.iter().enumerate() {
            if mask[i] < 0.5 {
                assert_eq!(*d, 0.0, "masked logit {i}");
            }
        }
    }

    /// The AVX2 head and the portable one, on the same rows (cells with nothing valid,
    /// components with one valid value or none, all-valid cells): the same log-probs,
    /// entropies and gradients to float rounding.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_and_portable_heads_agree() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: only the portable head runs here");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let cells = 40;
        let n = cells * 78;
        let l: Vec<f32> = (0..n).map(|_| rng.random_range(-6.0..6.0)).collect();
        let mut m: Vec<f32> = (0..n)
            .map(|i| {
                let p = [0.35, 1.0, 0.05, 0.0][(i / 78) % 4];
                rng.random_bool(p) as u8 as f32
            })
            .collect();
        m[78..78 + 6].fill(0.0); // a cell whose action types are all masked
        m[78 * 5 + 29..78 * 5 + 78].fill(0.0); // a cell whose 49 attack targets are masked
        m[78 * 5 + 40] = 1.0; // ... but one
        let a: Vec<f32> = (0..cells)
            .flat_map(|_| super::ACTION_COMPONENTS.map(|k| rng.random_range(0..k) as f32))
            .collect();
        let (g_lp, g_ent) = (0.7, -0.3);
        let want = super::head_row_lanes(&l, &m, &a);
        // SAFETY: AVX2 checked above.
        let got = unsafe { super::avx2::head_row(&l, &m, &a) };
        assert!(
            (want.0 - got.0).abs() <= 1e-5 * want.0.abs(),
            "log π {want:?} vs {got:?}"
        );
        assert!(
            (want.1 - got.1).abs() <= 1e-5 * want.1.abs(),
            "H {want:?} vs {got:?}"
        );
        let (mut dw, mut dg) = (vec![0f32; n], vec![0f32; n]);
        super::head_row_backward_lanes(&l, &m, &a, g_lp, g_ent, &mut dw);
        // SAFETY: as above.
        unsafe { super::avx2::head_row_backward(&l, &m, &a, g_lp, g_ent, &mut dg) };
        for i in 0..n {
            assert!(
                (dw[i] - dg[i]).abs() <= 1e-6,
                "d logits[{i}]: {} vs {}",
                dw[i],
                dg[i]
            );
            if m[i] < 0.5 {
                assert_eq!(dg[i], 0.0, "masked logit {i}");
            }
        }
        assert!(dg.iter().filter(|d| **d != 0.0).count() > n / 4);
    }

    /// The head's exp against f64's: a few ulp on [−87, 0], exactly 0 below (where e^{−1e8}
    /// and e^{−∞} must vanish, not come out as the smallest normal).
    #[test]
    fn the_heads_exp_is_within_a_few_ulp() {
        let mut worst = 0f64;
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let want = (x as f64).exp();
            let got = super::exp_nonpositive(x) as f64;
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 4e-7, "worst relative error {worst}");
        for x in [-87.01f32, -1e3, -1e8, f32::NEG_INFINITY] {
            assert_eq!(super::exp_nonpositive(x), 0.0, "e^{x}");
        }
    }
}
