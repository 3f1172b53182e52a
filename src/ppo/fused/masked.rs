//! The gridnet's masked multi-discrete head, log π(a|s) and its entropy, as one burn
//! operation with its own backward pass on Flex (as `ppo::fused::dense`). The composed form
//! (`gridnet::masked_log_prob_entropy_composed`: a mask fill, then per component a slice,
//! log-softmax, gather, exp and sums, each a node of burn's autodiff graph) passes over the
//! `[B, cells, 78]` logits about fifteen times forward and as often backward; this passes once
//! each way. Same semantics: masked logits count as −1e8 (gym-microrts' `CategoricalMasked`),
//! a component with nothing valid is uniform (its log-prob a constant, no gradient), masked
//! values add nothing to the entropy and get no gradient.

use super::{flex_f32, host_f32};
use crate::ppo::model::GRID_COMPONENTS;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{
    Autodiff, Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::prelude::*;

/// Logits per cell (the sum of the components' sizes).
const CELL: usize = 78;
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

/// One component of one cell: its log-softmax over the valid values into `lp` (masked
/// entries as the −1e8 logit gives them) and the probabilities into `p` (0 where masked), with
/// one `exp` per valid value; returns whether any value is valid.
#[inline]
fn component(l: &[f32], m: &[f32], lp: &mut [f32], p: &mut [f32]) -> bool {
    let n = l.len();
    let mut max = f32::NEG_INFINITY;
    for i in 0..n {
        if m[i] > 0.5 && l[i] > max {
            max = l[i];
        }
    }
    if max == f32::NEG_INFINITY {
        // Nothing valid: every logit is −1e8, the softmax uniform.
        lp[..n].fill(-(n as f32).ln());
        p[..n].fill(0.0);
        return false;
    }
    let mut z = 0f32;
    for i in 0..n {
        p[i] = if m[i] > 0.5 { (l[i] - max).exp() } else { 0.0 };
        z += p[i];
    }
    let (log_z, inv_z) = (z.ln(), 1.0 / z);
    for i in 0..n {
        lp[i] = if m[i] > 0.5 { l[i] - max } else { MASKED - max } - log_z;
        p[i] *= inv_z;
    }
    true
}

/// Whether a cell's mask has no valid value.
#[inline]
fn empty(m: &[f32]) -> bool {
    m.iter().all(|v| *v <= 0.5)
}

/// Rows (samples) per parallel task: enough work per task that the split pays.
const ROWS_PER_TASK: usize = 8;

/// (log π, entropy) of one sample's cells.
#[inline(never)]
fn head_row(l: &[f32], m: &[f32], a: &[f32]) -> (f32, f32) {
    let cells = l.len() / CELL;
    let (mut lp, mut p) = ([0f32; 49], [0f32; 49]);
    let (mut logp, mut ent) = (0f32, 0f32);
    for cell in 0..cells {
        let (lc, mc) = (&l[cell * CELL..][..CELL], &m[cell * CELL..][..CELL]);
        let ac = &a[cell * 7..][..7];
        if empty(mc) {
            // No valid value (a cell without a unit of the player's, most of a map): every
            // component uniform, no entropy. The same sum as below, without the softmaxes.
            for n in GRID_COMPONENTS {
                logp += -(n as f32).ln();
            }
            continue;
        }
        let mut off = 0;
        for (k, n) in GRID_COMPONENTS.into_iter().enumerate() {
            let any = component(&lc[off..off + n], &mc[off..off + n], &mut lp, &mut p);
            logp += lp[ac[k] as usize];
            if any {
                for i in 0..n {
                    ent -= p[i] * lp[i];
                }
            }
            off += n;
        }
    }
    (logp, ent)
}

/// d/d logits of one sample's g_lp·log π + g_ent·H into `dl` (zeros where masked).
#[inline(never)]
fn head_row_backward(l: &[f32], m: &[f32], a: &[f32], g_lp: f32, g_ent: f32, dl: &mut [f32]) {
    let cells = l.len() / CELL;
    let (mut lp, mut p) = ([0f32; 49], [0f32; 49]);
    for cell in 0..cells {
        let (lc, mc) = (&l[cell * CELL..][..CELL], &m[cell * CELL..][..CELL]);
        let ac = &a[cell * 7..][..7];
        if empty(mc) {
            continue; // no gradient: every component's softmax is uniform over −1e8 logits
        }
        let dc = &mut dl[cell * CELL..][..CELL];
        let mut off = 0;
        for (k, n) in GRID_COMPONENTS.into_iter().enumerate() {
            let mk = &mc[off..off + n];
            if component(&lc[off..off + n], mk, &mut lp, &mut p) {
                // H = −Σ p log p over the valid values; with S = Σ p (log p + 1):
                // dH/dl_j = −p_j (log p_j + 1 − S), d log p_a/dl_j = [j = a] − p_j.
                let mut s = 0f32;
                for i in 0..n {
                    s += p[i] * (lp[i] + 1.0);
                }
                let chosen = ac[k] as usize;
                for j in 0..n {
                    if mk[j] > 0.5 {
                        let hit = if j == chosen { 1.0 } else { 0.0 };
                        dc[off + j] = g_lp * (hit - p[j]) - g_ent * p[j] * (lp[j] + 1.0 - s);
                    }
                }
            }
            off += n;
        }
    }
}

impl MaskedHeadOps for Flex {
    fn masked_head(
        logits: FloatTensor<Self>,
        mask: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        use rayon::prelude::*;
        let b = logits.shape()[0];
        let (l, m, a) = (host_f32(&logits), host_f32(&mask), host_f32(&actions));
        let cells = l.len() / (b * CELL);
        // Rows are independent (no sum across them): the same numbers on any thread count.
        let rows: Vec<(f32, f32)> = (0..b)
            .into_par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|row| {
                let r = row * cells;
                head_row(
                    &l[r * CELL..(r + cells) * CELL],
                    &m[r * CELL..(r + cells) * CELL],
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
        let cells = l.len() / (b * CELL);
        let mut dl = vec![0f32; l.len()];
        dl.par_chunks_mut(cells * CELL)
            .with_min_len(ROWS_PER_TASK)
            .enumerate()
            .for_each(|(row, d)| {
                let r = row * cells;
                head_row_backward(
                    &l[r * CELL..(r + cells) * CELL],
                    &m[r * CELL..(r + cells) * CELL],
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
            for n in super::GRID_COMPONENTS {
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
}
