//! One minibatch step: the loss, its gradient (a gridnet minibatch in pieces on the pool, summed
//! in piece order), clipping and Adam.

use super::*;

impl Agent {
    /// One PPO step on the samples `idx` of `batch`. Returns `None` (and leaves the model
    /// untouched) when the loss or the gradient is not finite.
    pub fn train_minibatch(
        &mut self,
        batch: &TrainBatch,
        idx: &[usize],
        coefs: &LossCoefs,
        lr: f32,
        max_grad_norm: f32,
        norm_adv: bool,
    ) -> Option<StepStats> {
        let piece = if self.uses_pool() {
            self.piece
        } else {
            usize::MAX
        };
        self.pooled_mut(|agent| {
            let (mut grads, s) = agent.minibatch_grads(batch, idx, coefs, norm_adv, piece)?;
            let mut sq = GradSquares {
                grads: &grads,
                host: crate::ppo::fused::is_flex(&agent.device),
                total: 0.0,
                sum: None,
            };
            agent.model.visit(&mut sq);
            let grad_norm = sq.norm() as f32;
            if !grad_norm.is_finite() {
                return None;
            }
            if max_grad_norm > 0.0 && grad_norm > max_grad_norm {
                let mut scale = ScaleGrads {
                    grads: &mut grads,
                    scale: max_grad_norm / (grad_norm + 1e-6),
                };
                agent.model.visit(&mut scale);
            }
            // The model moves into the step (a clone would share every parameter's storage,
            // and the fused Adam would copy each one before writing it); an empty MLP holds
            // its place meanwhile.
            let model = std::mem::replace(&mut agent.model, Net::Mlp(ActorCritic::empty()));
            agent.model = model.step(&mut agent.optim, lr as f64, grads);
            Some(StepStats { grad_norm, ..s })
        })
    }

    /// The loss's gradient over the samples `idx` of `batch` (advantages normalized over all
    /// of them when `norm_adv`) and the step's statistics (`grad_norm` 0), or `None` when the
    /// loss is not finite. The samples are differentiated in pieces of `piece` samples, each on
    /// its own copy of the network (the same weights, its own autodiff graph), in parallel on
    /// rayon's pool; each piece's loss is weighted by its share of the samples and the
    /// gradients are summed in piece order, so the result is the minibatch's gradient and its
    /// bits do not depend on the number of threads (only on `piece`). This is how a gridnet
    /// update uses both cores for the whole pass, burn's serial parts (layout copies, buffer
    /// set-up, the autodiff graph) included, instead of only inside each fused operation.
    pub(super) fn minibatch_grads(
        &self,
        batch: &TrainBatch,
        idx: &[usize],
        coefs: &LossCoefs,
        norm_adv: bool,
        piece: usize,
    ) -> Option<(GradientsParams, StepStats)> {
        let d = self.obs_dim;
        let a = self.act_dim();
        let md = self.mask_dim();
        // Rows of a few values each: copied value by value into a zeroed Vec (`extend_from_slice`
        // made a memcpy call per row, 1 536 per CartPole minibatch; `push` a capacity check per
        // value), single values without the inner loop.
        let gather = |src: &[f32], w: usize, ids: &[usize]| -> Vec<f32> {
            let mut v = vec![0.0f32; ids.len() * w];
            if w == 1 {
                for (o, &i) in v.iter_mut().zip(ids) {
                    *o = src[i];
                }
                return v;
            }
            for (o, &i) in v.chunks_exact_mut(w.max(1)).zip(ids) {
                for (o, &x) in o.iter_mut().zip(&src[i * w..(i + 1) * w]) {
                    *o = x;
                }
            }
            v
        };
        let mut adv = gather(&batch.advantages, 1, idx);
        // Normalizing needs a spread: a minibatch of one sample keeps its raw advantage
        // (with torch's unbiased std it would become NaN, SB3 #325).
        if norm_adv && adv.len() > 1 {
            let n = adv.len() as f32;
            let mean = adv.iter().sum::<f32>() / n;
            let std = (adv.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / (n - 1.0)).sqrt();
            adv.iter_mut().for_each(|x| *x = (*x - mean) / (std + 1e-8));
        }
        let total = idx.len() as f32;
        // One piece's weighted gradient and statistics (loss value first).
        let run = |net: &Net, ids: &[usize], adv: &[f32]| -> Option<(GradientsParams, [f32; 6])> {
            let mut masks = Vec::with_capacity(ids.len() * md);
            if md > 0 {
                for &i in ids {
                    masks.extend_from_slice(&batch.masks[i * md..(i + 1) * md]);
                }
            }
            let TrainTerms {
                log_prob,
                entropy,
                value,
            } = net.policy().train_terms(
                self.cx(true),
                &gather(&batch.obs, d, ids),
                &gather(&batch.actions, a, ids),
                &masks,
            );
            let out = ppo_loss(
                log_prob,
                entropy,
                value,
                LossTargets {
                    old_logprob: &gather(&batch.old_logprob, 1, ids),
                    advantages: adv,
                    returns: &gather(&batch.returns, 1, ids),
                    old_values: &gather(&batch.old_values, 1, ids),
                },
                coefs,
            );
            if !out.loss_value.is_finite() {
                return None;
            }
            let w = ids.len() as f32 / total;
            let loss = if w == 1.0 {
                out.loss
            } else {
                out.loss.mul_scalar(w)
            };
            let stats = [
                out.loss_value,
                out.policy_loss,
                out.value_loss,
                out.entropy,
                out.approx_kl,
                out.clip_fraction,
            ]
            .map(|x| x * w);
            Some((net.grads(loss), stats))
        };
        // The browser build has no gridnet, so one piece always (and no code for more).
        #[cfg(target_arch = "wasm32")]
        let (grads, st) = {
            let _ = piece;
            run(&self.model, idx, &adv)?
        };
        #[cfg(not(target_arch = "wasm32"))]
        let (grads, st) = {
            use rayon::prelude::*;
            let parts: Vec<Option<(GradientsParams, [f32; 6])>> = if idx.len() <= piece {
                vec![run(&self.model, idx, &adv)]
            } else {
                idx.par_chunks(piece)
                    .zip(adv.par_chunks(piece))
                    .map(|(ids, adv)| run(&self.model.releafed(), ids, adv))
                    .collect()
            };
            let mut parts = parts.into_iter().collect::<Option<Vec<_>>>()?.into_iter();
            let (mut grads, mut st) = parts.next()?;
            for (mut g, s) in parts {
                self.model.visit(&mut AddGrads {
                    into: &mut grads,
                    from: &mut g,
                });
                for (a, b) in st.iter_mut().zip(s) {
                    *a += b;
                }
            }
            (grads, st)
        };
        if !st[0].is_finite() {
            return None;
        }
        let [
            _,
            policy_loss,
            value_loss,
            entropy,
            approx_kl,
            clip_fraction,
        ] = st;
        Some((
            grads,
            StepStats {
                policy_loss,
                value_loss,
                entropy,
                approx_kl,
                clip_fraction,
                grad_norm: 0.0,
            },
        ))
    }
}
