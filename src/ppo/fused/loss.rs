//! PPO's loss (Schulman et al. 2017, as CleanRL writes it): clipped surrogate, value loss
//! (optionally clipped around the old values) and entropy bonus.
//!
//! On Flex devices the loss, its five statistics and its gradient are one burn operation (a
//! backend extension with its own backward pass, as `ppo::fused::dense`): about thirty tensor
//! operations on `[B]` vectors, each a node of burn's autodiff graph, become one pass over
//! the samples forward and one backward. Other backends compose burn's operations
//! ([`ppo_loss_composed`], also the reference the fused version is tested against).

use super::{flex_f32, host_f32, is_flex};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::{Autodiff, Backend, Flex, backend_extension, tensor::FloatTensor};
use burn::prelude::*;

/// Coefficients of the loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossCoefs {
    pub clip_coef: f32,
    pub clip_vloss: bool,
    pub vf_coef: f32,
    pub ent_coef: f32,
}

/// The scalar loss (differentiable) and its parts (as numbers, for logging).
pub struct LossOutput {
    pub loss: Tensor<1>,
    /// The loss's value (read with the statistics in one host transfer).
    pub loss_value: f32,
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    pub approx_kl: f32,
    pub clip_fraction: f32,
}

/// What the samples of a minibatch bring to the loss, each `[B]`: their log-probs and values
/// at collection, advantages (already normalized if wanted) and returns.
#[derive(Debug, Clone, Copy)]
pub struct LossTargets<'a> {
    pub old_logprob: &'a [f32],
    pub advantages: &'a [f32],
    pub returns: &'a [f32],
    pub old_values: &'a [f32],
}

/// The fused loss, per backend (Flex only; see the module docs).
#[backend_extension(Flex, Autodiff)]
pub trait PpoLossOps: Backend {
    /// `[6]`: loss, policy loss, value loss, entropy, approx. KL, clip fraction. `targets` is
    /// `[4, B]`: old log-probs, advantages, returns, old values. Only the loss (element 0)
    /// is differentiable; the statistics are numbers for logging.
    fn ppo_loss(
        new_logprob: FloatTensor<Self>,
        entropy: FloatTensor<Self>,
        new_value: FloatTensor<Self>,
        targets: FloatTensor<Self>,
        coefs: LossCoefs,
    ) -> FloatTensor<Self>;

    /// d loss / d (new log-prob, entropy, new value), each `[B]`, times `grad[0]`.
    fn ppo_loss_backward(
        new_logprob: FloatTensor<Self>,
        new_value: FloatTensor<Self>,
        targets: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        coefs: LossCoefs,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

fn flex1(v: Vec<f32>) -> burn_flex::FlexTensor {
    let n = v.len();
    flex_f32(v, vec![n])
}

/// One sample's terms: (pg, d pg/d log-prob, value loss term, d value term/d value, ratio).
#[inline]
fn sample_terms(lp: f32, v: f32, olp: f32, a: f32, ret: f32, ov: f32, c: &LossCoefs) -> [f32; 5] {
    let r = (lp - olp).exp();
    let pg1 = -a * r;
    let pg2 = -a * r.clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef);
    // max(pg1, pg2): the clipped side only wins where the ratio is clipped (gradient 0).
    let (pg, dpg) = if pg1 >= pg2 {
        (pg1, -a * r)
    } else {
        (pg2, 0.0)
    };
    let (vl, dv) = if c.clip_vloss {
        let u = (v - ret) * (v - ret);
        let d = v - ov;
        let vc = ov + d.clamp(-c.clip_coef, c.clip_coef);
        let cl = (vc - ret) * (vc - ret);
        if u >= cl {
            (u, v - ret)
        } else {
            let inside = d > -c.clip_coef && d < c.clip_coef;
            (cl, if inside { vc - ret } else { 0.0 })
        }
    } else {
        ((v - ret) * (v - ret), v - ret)
    };
    [pg, dpg, vl, dv, r]
}

/// [`sample_terms`] of every sample; `tg` holds old log-probs, advantages, returns and old
/// values, `n` each.
fn all_terms(lp: &[f32], v: &[f32], tg: &[f32], c: &LossCoefs) -> Vec<[f32; 5]> {
    let n = lp.len();
    let (olp, adv, ret, ov) = (&tg[..n], &tg[n..2 * n], &tg[2 * n..3 * n], &tg[3 * n..]);
    (0..n)
        .map(|i| sample_terms(lp[i], v[i], olp[i], adv[i], ret[i], ov[i], c))
        .collect()
}

impl PpoLossOps for Flex {
    fn ppo_loss(
        new_logprob: FloatTensor<Self>,
        entropy: FloatTensor<Self>,
        new_value: FloatTensor<Self>,
        targets: FloatTensor<Self>,
        c: LossCoefs,
    ) -> FloatTensor<Self> {
        let (lp, ent, v, tg) = (
            host_f32(&new_logprob),
            host_f32(&entropy),
            host_f32(&new_value),
            host_f32(&targets),
        );
        let n = lp.len();
        let (mut pg, mut vl, mut kl, mut clipped) = (0f64, 0f64, 0f64, 0usize);
        for (i, [p, _, l, _, r]) in all_terms(&lp, &v, &tg, &c).into_iter().enumerate() {
            pg += p as f64;
            vl += l as f64;
            kl += ((r - 1.0) - (lp[i] - tg[i])) as f64;
            clipped += usize::from((r - 1.0).abs() > c.clip_coef);
        }
        let e: f64 = ent.iter().map(|x| *x as f64).sum();
        let k = n.max(1) as f64;
        let (pg, vl, e) = (pg / k, 0.5 * vl / k, e / k);
        let loss = pg - c.ent_coef as f64 * e + c.vf_coef as f64 * vl;
        flex1(vec![
            loss as f32,
            pg as f32,
            vl as f32,
            e as f32,
            (kl / k) as f32,
            (clipped as f64 / k) as f32,
        ])
    }

    fn ppo_loss_backward(
        new_logprob: FloatTensor<Self>,
        new_value: FloatTensor<Self>,
        targets: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        c: LossCoefs,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (lp, v, tg, g) = (
            host_f32(&new_logprob),
            host_f32(&new_value),
            host_f32(&targets),
            host_f32(&grad),
        );
        let n = lp.len();
        let g0 = g[0] / n.max(1) as f32;
        // 0.5·(v − R)² → (v − R), times the value coefficient.
        let (dlp, dv): (Vec<f32>, Vec<f32>) = all_terms(&lp, &v, &tg, &c)
            .into_iter()
            .map(|[_, dp, _, d, _]| (g0 * dp, g0 * c.vf_coef * d))
            .unzip();
        (flex1(dlp), flex1(vec![-g0 * c.ent_coef; n]), flex1(dv))
    }
}

impl<B: Backend + PpoLossOps, C: CheckpointStrategy> PpoLossOps for Autodiff<B, C> {
    fn ppo_loss(
        new_logprob: FloatTensor<Self>,
        entropy: FloatTensor<Self>,
        new_value: FloatTensor<Self>,
        targets: FloatTensor<Self>,
        coefs: LossCoefs,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Loss;

        impl<B: Backend + PpoLossOps> Backward<B, 3> for Loss {
            type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>, LossCoefs);

            fn backward(
                self,
                ops: Ops<Self::State, 3>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (lp, v, targets, coefs) = ops.state;
                let [node_lp, node_ent, node_v] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (dlp, dent, dv) = B::ppo_loss_backward(lp, v, targets, grad, coefs);
                for (node, g) in [(node_lp, dlp), (node_ent, dent), (node_v, dv)] {
                    if let Some(node) = node {
                        grads.register::<B>(node.id, g);
                    }
                }
            }
        }

        let (lp, lp_node) = new_logprob.into_parts();
        let (ent, ent_node) = entropy.into_parts();
        let (v, v_node) = new_value.into_parts();
        let targets = targets.into_primitive();
        match Loss
            .prepare::<C>([lp_node, ent_node, v_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let out = B::ppo_loss(lp.clone(), ent, v.clone(), targets.clone(), coefs);
                prep.finish((lp, v, targets, coefs), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::ppo_loss(lp, ent, v, targets, coefs)),
        }
    }

    fn ppo_loss_backward(
        _new_logprob: FloatTensor<Self>,
        _new_value: FloatTensor<Self>,
        _targets: FloatTensor<Self>,
        _grad: FloatTensor<Self>,
        _coefs: LossCoefs,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        unreachable!("the loss's backward pass runs on the inner backend")
    }
}

/// The loss of a minibatch from the policy's and critic's outputs (each `[B]`, on the
/// training device) and the samples' targets; one operation on Flex (see the module docs).
pub fn ppo_loss(
    new_logprob: Tensor<1>,
    entropy: Tensor<1>,
    new_value: Tensor<1>,
    targets: LossTargets<'_>,
    c: &LossCoefs,
) -> LossOutput {
    let device = new_logprob.device();
    let n = targets.old_logprob.len();
    let t1 = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [v.len()]), &device);
    if !is_flex(&device) {
        return ppo_loss_composed(
            new_logprob,
            entropy,
            new_value,
            t1(targets.old_logprob),
            t1(targets.advantages),
            t1(targets.returns),
            t1(targets.old_values),
            c,
        );
    }
    let mut tg = Vec::with_capacity(4 * n);
    for part in [
        targets.old_logprob,
        targets.advantages,
        targets.returns,
        targets.old_values,
    ] {
        tg.extend_from_slice(part);
    }
    let tg = Tensor::<2>::from_data(TensorData::new(tg, [4, n]), &device);
    let out = Tensor::<1>::from_dispatch(<burn::backend::Dispatch as PpoLossOps>::ppo_loss(
        new_logprob.into_dispatch(),
        entropy.into_dispatch(),
        new_value.into_dispatch(),
        tg.into_dispatch(),
        *c,
    ));
    let stats: Vec<f32> = out
        .clone()
        .detach()
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 statistics");
    LossOutput {
        loss: out.narrow(0, 0, 1),
        loss_value: stats[0],
        policy_loss: stats[1],
        value_loss: stats[2],
        entropy: stats[3],
        approx_kl: stats[4],
        clip_fraction: stats[5],
    }
}

/// burn's own operations: the loss for non-Flex devices and the reference of the fused one.
/// All inputs are `[B]`: the new log-probs, entropies and values under the current
/// parameters, and the old log-probs, advantages (already normalized if wanted), returns and
/// old values of the samples.
#[allow(clippy::too_many_arguments)]
pub fn ppo_loss_composed(
    new_logprob: Tensor<1>,
    entropy: Tensor<1>,
    new_value: Tensor<1>,
    old_logprob: Tensor<1>,
    advantages: Tensor<1>,
    returns: Tensor<1>,
    old_values: Tensor<1>,
    c: &LossCoefs,
) -> LossOutput {
    let logratio = new_logprob - old_logprob;
    let ratio = logratio.clone().exp();
    // http://joschu.net/blog/kl-approx.html: E[(r − 1) − log r]
    let approx_kl = (ratio.clone().sub_scalar(1.0) - logratio).mean().detach();
    let clip_fraction = ratio
        .clone()
        .sub_scalar(1.0)
        .abs()
        .greater_elem(c.clip_coef)
        .float()
        .mean()
        .detach();
    let pg1 = advantages.clone().neg() * ratio.clone();
    let pg2 = advantages.neg() * ratio.clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef);
    let pg_loss = pg1.max_pair(pg2).mean();
    let v_loss = if c.clip_vloss {
        let unclipped = (new_value.clone() - returns.clone()).powi_scalar(2);
        let clipped_v =
            old_values.clone() + (new_value - old_values).clamp(-c.clip_coef, c.clip_coef);
        let clipped = (clipped_v - returns).powi_scalar(2);
        unclipped.max_pair(clipped).mean().mul_scalar(0.5)
    } else {
        (new_value - returns).powi_scalar(2).mean().mul_scalar(0.5)
    };
    let ent = entropy.mean();
    let loss =
        pg_loss.clone() - ent.clone().mul_scalar(c.ent_coef) + v_loss.clone().mul_scalar(c.vf_coef);
    // Every statistic in one host transfer (a read per scalar cost a sync each).
    let stats: Vec<f32> = Tensor::cat(
        vec![
            loss.clone().detach(),
            pg_loss.detach(),
            v_loss.detach(),
            ent.detach(),
            approx_kl,
            clip_fraction,
        ],
        0,
    )
    .into_data()
    .convert::<f32>()
    .try_into_vec::<f32>()
    .expect("f32 statistics");
    LossOutput {
        loss,
        loss_value: stats[0],
        policy_loss: stats[1],
        value_loss: stats[2],
        entropy: stats[3],
        approx_kl: stats[4],
        clip_fraction: stats[5],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::fused::vals;

    fn t(v: &[f32], device: &Device) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
    }

    /// The fused loss (Flex) and the composed one (burn's operations) on the same inputs.
    #[allow(clippy::too_many_arguments)]
    fn both(
        lp: &[f32],
        ent: &[f32],
        v: &[f32],
        olp: &[f32],
        adv: &[f32],
        ret: &[f32],
        ov: &[f32],
        c: &LossCoefs,
        device: &Device,
    ) -> [LossOutput; 2] {
        let fused = ppo_loss(
            t(lp, device),
            t(ent, device),
            t(v, device),
            LossTargets {
                old_logprob: olp,
                advantages: adv,
                returns: ret,
                old_values: ov,
            },
            c,
        );
        let composed = ppo_loss_composed(
            t(lp, device),
            t(ent, device),
            t(v, device),
            t(olp, device),
            t(adv, device),
            t(ret, device),
            t(ov, device),
            c,
        );
        [fused, composed]
    }

    #[test]
    fn loss_matches_hand_computation() {
        // Two samples, clip 0.2.
        // Sample 0: log r = ln 1.5 → r = 1.5, A = +1: min(1.5, clip 1.2) = 1.2 → pg = −1.2
        // Sample 1: log r = ln 0.5 → r = 0.5, A = −2: max(−(−2)(0.5), −(−2)(0.8)) = max(1, 1.6) = 1.6
        // pg_loss = mean(−1.2, 1.6) = 0.2
        let lp_old = [0.0f32, 0.0];
        let lp_new = [1.5f32.ln(), 0.5f32.ln()];
        let adv = [1.0f32, -2.0];
        // Values: new (2.0, 0.0), old (1.0, 0.5), returns (3.0, 1.0)
        // unclipped: (2−3)² = 1, (0−1)² = 1
        // clipped: v = old + clamp(new − old, ±0.2) = (1.2, 0.3) → (1.2−3)² = 3.24, (0.3−1)² = 0.49
        // max: (3.24, 1) → mean 2.12 → × 0.5 = 1.06;  without clipping 0.5·mean(1, 1) = 0.5
        let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
        for device in [Device::flex(), Device::flex().autodiff()] {
            let c = LossCoefs {
                clip_coef: 0.2,
                clip_vloss: true,
                vf_coef: 0.5,
                ent_coef: 0.01,
            };
            let args = (
                &lp_new,
                &[0.7, 0.9],
                &[2.0, 0.0],
                &lp_old,
                &adv,
                &[3.0, 1.0],
                &[1.0, 0.5],
            );
            for out in both(
                args.0, args.1, args.2, args.3, args.4, args.5, args.6, &c, &device,
            ) {
                assert!(close(out.policy_loss, 0.2), "{}", out.policy_loss);
                assert!(close(out.value_loss, 1.06), "{}", out.value_loss);
                assert!(close(out.entropy, 0.8));
                // loss = 0.2 − 0.01·0.8 + 0.5·1.06 = 0.722
                assert!(close(out.loss_value, 0.722));
                assert!(close(out.loss.into_scalar::<f32>(), 0.722));
                // approx_kl = mean((1.5 − 1) − ln 1.5, (0.5 − 1) − ln 0.5)
                assert!(close(
                    out.approx_kl,
                    (0.5 - 1.5f32.ln() + (-0.5 - 0.5f32.ln())) / 2.0
                ));
                // |r − 1| > 0.2 for both samples.
                assert!(close(out.clip_fraction, 1.0));
            }
            let c = LossCoefs {
                clip_coef: 0.2,
                clip_vloss: false,
                vf_coef: 1.0,
                ent_coef: 0.0,
            };
            for out in both(
                args.0, args.1, args.2, args.3, args.4, args.5, args.6, &c, &device,
            ) {
                assert!(close(out.value_loss, 0.5));
                assert!(close(out.loss.into_scalar::<f32>(), 0.7));
            }
        }
    }

    /// Gradients of the fused loss against burn's autodiff through the composed one, on 64
    /// samples where some ratios and values are clipped and some not, both value-loss forms.
    #[test]
    fn fused_gradients_match_the_composed_loss() {
        let device = Device::flex().autodiff();
        let mut s = 7u32;
        let mut r = move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        };
        let n = 64;
        let mut col = |scale: f32| -> Vec<f32> { (0..n).map(|_| r() * scale).collect() };
        let (lp, ent, v) = (col(0.5), col(1.0), col(1.0));
        let (olp, adv, ret, ov) = (col(0.5), col(2.0), col(1.0), col(1.0));
        for clip_vloss in [true, false] {
            let c = LossCoefs {
                clip_coef: 0.2,
                clip_vloss,
                vf_coef: 0.5,
                ent_coef: 0.01,
            };
            let grads = |fused: bool| {
                let (a, b, d) = (
                    t(&lp, &device).require_grad(),
                    t(&ent, &device).require_grad(),
                    t(&v, &device).require_grad(),
                );
                let out = if fused {
                    ppo_loss(
                        a.clone(),
                        b.clone(),
                        d.clone(),
                        LossTargets {
                            old_logprob: &olp,
                            advantages: &adv,
                            returns: &ret,
                            old_values: &ov,
                        },
                        &c,
                    )
                } else {
                    ppo_loss_composed(
                        a.clone(),
                        b.clone(),
                        d.clone(),
                        t(&olp, &device),
                        t(&adv, &device),
                        t(&ret, &device),
                        t(&ov, &device),
                        &c,
                    )
                };
                let stats = [
                    out.loss_value,
                    out.policy_loss,
                    out.value_loss,
                    out.approx_kl,
                    out.clip_fraction,
                ];
                let g = (out.loss * 3.0).backward();
                (stats, [a, b, d].map(|x| vals(x.grad(&g).unwrap())))
            };
            let (fused, composed) = (grads(true), grads(false));
            // The samples cover both sides of the ratio clip.
            assert!(
                composed.0[4] > 0.1 && composed.0[4] < 0.9,
                "{:?}",
                composed.0
            );
            for (x, y) in fused.0.iter().zip(&composed.0) {
                assert!(
                    (x - y).abs() < 1e-5,
                    "statistics {:?} vs {:?}",
                    fused.0,
                    composed.0
                );
            }
            for k in 0..3 {
                for (x, y) in fused.1[k].iter().zip(&composed.1[k]) {
                    assert!(
                        (x - y).abs() < 1e-6,
                        "input {k} (clip_vloss {clip_vloss}): {x} vs {y}"
                    );
                }
            }
        }
    }
}
