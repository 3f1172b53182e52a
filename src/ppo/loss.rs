//! PPO's loss (Schulman et al. 2017, as CleanRL writes it): clipped surrogate, value loss
//! (optionally clipped around the old values) and entropy bonus.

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

/// All inputs are `[B]`: the new log-probs, entropies and values under the current
/// parameters, and the old log-probs, advantages (already normalized if wanted), returns and
/// old values of the samples.
#[allow(clippy::too_many_arguments)]
pub fn ppo_loss(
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

    fn t(v: &[f32]) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), &Device::flex())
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
        let out = ppo_loss(
            t(&lp_new),
            t(&[0.7, 0.9]),
            t(&[2.0, 0.0]),
            t(&lp_old),
            t(&adv),
            t(&[3.0, 1.0]),
            t(&[1.0, 0.5]),
            &LossCoefs {
                clip_coef: 0.2,
                clip_vloss: true,
                vf_coef: 0.5,
                ent_coef: 0.01,
            },
        );
        let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
        assert!(close(out.policy_loss, 0.2), "{}", out.policy_loss);
        assert!(close(out.value_loss, 1.06), "{}", out.value_loss);
        assert!(close(out.entropy, 0.8));
        // loss = 0.2 − 0.01·0.8 + 0.5·1.06 = 0.722
        assert!(close(out.loss.into_scalar::<f32>(), 0.722));
        // approx_kl = mean((1.5 − 1) − ln 1.5, (0.5 − 1) − ln 0.5) = mean(0.0945349, 0.1931472)
        assert!(close(
            out.approx_kl,
            (0.5 - 1.5f32.ln() + (-0.5 - 0.5f32.ln())) / 2.0
        ));
        // |r − 1| > 0.2 for both samples.
        assert!(close(out.clip_fraction, 1.0));
        let out = ppo_loss(
            t(&lp_new),
            t(&[0.7, 0.9]),
            t(&[2.0, 0.0]),
            t(&lp_old),
            t(&adv),
            t(&[3.0, 1.0]),
            t(&[1.0, 0.5]),
            &LossCoefs {
                clip_coef: 0.2,
                clip_vloss: false,
                vf_coef: 1.0,
                ent_coef: 0.0,
            },
        );
        assert!(close(out.value_loss, 0.5));
        assert!(close(out.loss.into_scalar::<f32>(), 0.7));
    }
}
