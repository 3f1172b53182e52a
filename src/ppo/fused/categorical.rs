//! The categorical policy's log-probability and entropy straight from its logits `h`:
//! `log π(a) = h_a − lse(h)` and `H = −Σⱼ πⱼ log πⱼ`, each one burn operation with its own
//! backward pass on Flex (as `ppo::fused::dense`). Composed, the log-softmax, gather, exp,
//! product, sum and negation are a dozen autodiff nodes on `[B, n]` tensors with n = 2 on
//! CartPole: no arithmetic to speak of, all bookkeeping. Other backends compose burn's
//! operations (`model::log_prob_entropy`), and so does the browser build (this module is
//! native only: the page's .wasm has a size budget).
//!
//! Gradients: `∂ log π(a)/∂h_k = [k = a] − π_k` and `∂H/∂h_k = −π_k (log π_k + H)`.

use super::dense::exp_nonpositive;
use super::{flex_f32, host_f32, log_softmax_rows};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{
    Autodiff, Backend, Flex, TensorMetadata, backend_extension, tensor::FloatTensor,
};
use burn::prelude::*;

/// The fused categorical head (Flex only). The forward passes save the log-softmax `l`
/// `[B, n]` (not the logits), so the backward passes need no logarithm: `π = exp(l)`.
#[backend_extension(Flex, Autodiff)]
pub trait CategoricalOps: Backend {
    /// `[B]` log-probabilities of `actions` `[B, 1]` (indices as floats) under the logits
    /// `[B, n]`.
    fn categorical_log_prob(
        logits: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// d/d logits `[B, n]` of Σᵢ gradᵢ·log πᵢ(aᵢ), from the log-softmax `l`.
    fn categorical_log_prob_backward(
        l: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// `[B]` entropies of the rows of `logits` `[B, n]`.
    fn categorical_entropy(logits: FloatTensor<Self>) -> FloatTensor<Self>;

    /// d/d logits `[B, n]` of Σᵢ gradᵢ·Hᵢ, from the log-softmax `l`.
    fn categorical_entropy_backward(
        l: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// The rows' log-softmax `[B, n]` (what the tracked forward passes save).
    fn categorical_log_softmax(logits: FloatTensor<Self>) -> FloatTensor<Self>;

    /// `l[i, actions[i]]` `[B]`: the log-probabilities from the log-softmax `l`.
    fn categorical_pick(l: FloatTensor<Self>, actions: FloatTensor<Self>) -> FloatTensor<Self>;

    /// `−Σⱼ exp(l)·l` per row `[B]`: the entropies from the log-softmax `l`.
    fn categorical_entropy_of(l: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// The action index stored as a float, checked against the row's width.
fn index(a: f32, n: usize) -> usize {
    let i = a as usize;
    assert!(
        a >= 0.0 && i < n && i as f32 == a,
        "categorical action {a} is not one of 0..{n}"
    );
    i
}

avx2_kernel! {
    /// e^l of every log-probability, in one pass over all rows (row by row, two-wide rows
    /// did not vectorize).
    fn probabilities(lv: &[f32]) -> Vec<f32> {
        lv.iter().map(|&lk| exp_nonpositive(lk)).collect()
    }
}

impl CategoricalOps for Flex {
    fn categorical_log_prob(
        logits: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        Self::categorical_pick(Self::categorical_log_softmax(logits), actions)
    }

    fn categorical_log_prob_backward(
        l: FloatTensor<Self>,
        actions: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let n = l.shape()[1];
        let (lv, act, g) = (host_f32(&l), host_f32(&actions), host_f32(&grad));
        // The probabilities in one pass over all values (it vectorizes), then each row's.
        let mut dh = probabilities(&lv);
        for (i, d) in dh.chunks_exact_mut(n).enumerate() {
            let a = index(act[i], n);
            for (k, v) in d.iter_mut().enumerate() {
                *v = g[i] * (if k == a { 1.0 } else { 0.0 } - *v);
            }
        }
        flex_f32(dh, l.shape().to_vec())
    }

    fn categorical_entropy(logits: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::categorical_entropy_of(Self::categorical_log_softmax(logits))
    }

    fn categorical_entropy_backward(
        l: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let n = l.shape()[1];
        let (lv, g) = (host_f32(&l), host_f32(&grad));
        let mut dh = probabilities(&lv);
        for (i, (row, d)) in lv.chunks_exact(n).zip(dh.chunks_exact_mut(n)).enumerate() {
            let mut ent = 0f32;
            for (v, &lk) in d.iter().zip(row) {
                ent -= *v * lk;
            }
            for (v, &lk) in d.iter_mut().zip(row) {
                *v *= -g[i] * (lk + ent);
            }
        }
        flex_f32(dh, l.shape().to_vec())
    }

    fn categorical_log_softmax(logits: FloatTensor<Self>) -> FloatTensor<Self> {
        let n = logits.shape()[1];
        let h = host_f32(&logits);
        let mut l = vec![0f32; h.len()];
        log_softmax_rows(&h, n, &mut l);
        flex_f32(l, logits.shape().to_vec())
    }

    fn categorical_pick(l: FloatTensor<Self>, actions: FloatTensor<Self>) -> FloatTensor<Self> {
        let n = l.shape()[1];
        let (lv, act) = (host_f32(&l), host_f32(&actions));
        let out: Vec<f32> = lv
            .chunks_exact(n)
            .zip(act.iter())
            .map(|(row, &a)| row[index(a, n)])
            .collect();
        let b = out.len();
        flex_f32(out, vec![b])
    }

    fn categorical_entropy_of(l: FloatTensor<Self>) -> FloatTensor<Self> {
        let n = l.shape()[1];
        let lv = host_f32(&l);
        let p = probabilities(&lv);
        let out: Vec<f32> = lv
            .chunks_exact(n)
            .zip(p.chunks_exact(n))
            .map(|(row, p)| -row.iter().zip(p).map(|(&lk, &pk)| pk * lk).sum::<f32>())
            .collect();
        let b = out.len();
        flex_f32(out, vec![b])
    }
}

impl<B: Backend + CategoricalOps, C: CheckpointStrategy> CategoricalOps for Autodiff<B, C> {
    fn categorical_log_prob(
        logits: FloatTensor<Self>,
        actions: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct LogProb;

        impl<B: Backend + CategoricalOps> Backward<B, 1> for LogProb {
            type State = (FloatTensor<B>, FloatTensor<B>);

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (l, actions) = ops.state;
                let [node] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                if let Some(node) = node {
                    grads
                        .register::<B>(node.id, B::categorical_log_prob_backward(l, actions, grad));
                }
            }
        }

        let (h, h_node) = logits.into_parts();
        let act = actions.into_primitive();
        match LogProb.prepare::<C>([h_node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let l = B::categorical_log_softmax(h);
                let out = B::categorical_pick(l.clone(), act.clone());
                prep.finish((l, act), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::categorical_log_prob(h, act)),
        }
    }

    fn categorical_log_prob_backward(
        _l: FloatTensor<Self>,
        _actions: FloatTensor<Self>,
        _grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        unreachable!("the log-probability's backward pass runs on the inner backend")
    }

    fn categorical_entropy(logits: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Entropy;

        impl<B: Backend + CategoricalOps> Backward<B, 1> for Entropy {
            type State = FloatTensor<B>;

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let [node] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                if let Some(node) = node {
                    grads.register::<B>(node.id, B::categorical_entropy_backward(ops.state, grad));
                }
            }
        }

        let (h, h_node) = logits.into_parts();
        match Entropy.prepare::<C>([h_node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let l = B::categorical_log_softmax(h);
                let out = B::categorical_entropy_of(l.clone());
                prep.finish(l, out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::categorical_entropy(h)),
        }
    }

    fn categorical_entropy_backward(
        _l: FloatTensor<Self>,
        _grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        unreachable!("the entropy's backward pass runs on the inner backend")
    }

    fn categorical_log_softmax(_logits: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("the saved log-softmax is computed on the inner backend")
    }

    fn categorical_pick(_l: FloatTensor<Self>, _actions: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("runs on the inner backend")
    }

    fn categorical_entropy_of(_l: FloatTensor<Self>) -> FloatTensor<Self> {
        unreachable!("runs on the inner backend")
    }
}

/// log π(actions) and the entropy, both `[B]`, of a categorical head with `logits` `[B, n]`
/// and `actions` `[B, 1]` (Flex devices; see `model::log_prob_entropy`).
pub fn categorical_log_prob_entropy(
    logits: Tensor<2>,
    actions: Tensor<2>,
) -> (Tensor<1>, Tensor<1>) {
    type D = burn::backend::Dispatch;
    let lp = <D as CategoricalOps>::categorical_log_prob(
        logits.clone().into_dispatch(),
        actions.into_dispatch(),
    );
    let ent = <D as CategoricalOps>::categorical_entropy(logits.into_dispatch());
    (Tensor::from_dispatch(lp), Tensor::from_dispatch(ent))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::fused::vals;
    use crate::ppo::model::categorical_log_prob_entropy_composed;

    /// Values and the logits' gradient against burn's composed head (log-softmax, gather,
    /// exp, sum) and against the formulas in f64, on rows wide and narrow, with large logits
    /// (the max shift matters) and every action index.
    #[test]
    fn fused_categorical_head_matches_the_composed_one_and_the_formulas() {
        let device = Device::flex().autodiff();
        for (b, n) in [(1, 2), (7, 2), (9, 5), (4, 1)] {
            let hv: Vec<f32> = (0..b * n)
                .map(|i| ((i * 37 % 11) as f32 - 5.0) * if i % 3 == 0 { 20.0 } else { 0.7 })
                .collect();
            let av: Vec<f32> = (0..b).map(|i| (i % n) as f32).collect();
            let (wl, we): (Vec<f32>, Vec<f32>) = (0..b)
                .map(|i| (i as f32 - 1.5, 0.3 * i as f32 + 0.1))
                .unzip();
            let run = |fused: bool| {
                let h = Tensor::<2>::from_data(TensorData::new(hv.clone(), [b, n]), &device)
                    .require_grad();
                let a = Tensor::<2>::from_data(TensorData::new(av.clone(), [b, 1]), &device);
                let (lp, ent) = if fused {
                    categorical_log_prob_entropy(h.clone(), a)
                } else {
                    categorical_log_prob_entropy_composed(h.clone(), a)
                };
                let t =
                    |v: &Vec<f32>| Tensor::<1>::from_data(TensorData::new(v.clone(), [b]), &device);
                let (lpv, entv) = (vals(lp.clone().detach()), vals(ent.clone().detach()));
                let g = (lp * t(&wl) + ent * t(&we)).sum().backward();
                [lpv, entv, vals(h.grad(&g).unwrap())]
            };
            let (f, c) = (run(true), run(false));
            for k in 0..3 {
                assert_eq!(f[k].len(), c[k].len());
                for (x, y) in f[k].iter().zip(&c[k]) {
                    assert!(
                        (x - y).abs() < 1e-5 * (1.0 + y.abs()),
                        "{b}x{n} part {k}: {:?} vs {:?}",
                        f[k],
                        c[k]
                    );
                }
            }
            // The formulas in f64.
            for i in 0..b {
                let row: Vec<f64> = hv[i * n..(i + 1) * n].iter().map(|&x| x as f64).collect();
                let m = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let z: f64 = row.iter().map(|x| (x - m).exp()).sum();
                let p: Vec<f64> = row.iter().map(|x| (x - m).exp() / z).collect();
                let a = av[i] as usize;
                let ent: f64 = -p
                    .iter()
                    .map(|&q| if q > 0.0 { q * q.ln() } else { 0.0 })
                    .sum::<f64>();
                assert!((f[0][i] as f64 - p[a].ln()).abs() < 1e-4 * (1.0 + p[a].ln().abs()));
                assert!((f[1][i] as f64 - ent).abs() < 1e-5);
                for k in 0..n {
                    let lnp = if p[k] > 0.0 { p[k].ln() } else { 0.0 };
                    let want = wl[i] as f64 * ((k == a) as u8 as f64 - p[k])
                        - we[i] as f64 * p[k] * (lnp + ent);
                    let got = f[2][i * n + k] as f64;
                    assert!(
                        (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                        "grad ({i},{k}): {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "is not one of")]
    fn an_action_outside_the_head_is_refused() {
        let device = Device::flex();
        let h = Tensor::<2>::from_data(TensorData::new(vec![0.0f32, 1.0], [1, 2]), &device);
        let a = Tensor::<2>::from_data(TensorData::new(vec![2.0f32], [1, 1]), &device);
        let _ = vals(categorical_log_prob_entropy(h, a).0);
    }
}
