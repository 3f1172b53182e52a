//! The actor-critic: two tanh MLPs (CleanRL's layout and orthogonal initialization), a
//! categorical head for `Discrete` actions or a Gaussian with a state-independent log-std for
//! `Box` actions, and optional NoisyLinear layers appended to the actor.
//!
//! Initialization uses pgae's own seeded generator, so a run's seed fixes the initial weights
//! on every backend and platform.

use super::fused::dense::dense;
use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Standard normal draws from any `Rng` (Box–Muller; the same numbers everywhere).
pub fn normal(rng: &mut impl Rng) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// A `rows × cols` matrix (row-major) with orthonormal columns (rows ≥ cols) or rows, times
/// `gain` (as `torch.nn.init.orthogonal_`).
pub fn orthogonal(rows: usize, cols: usize, gain: f32, rng: &mut impl Rng) -> Vec<f32> {
    let (n, k) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    // k Gaussian vectors of length n, orthonormalized by modified Gram–Schmidt.
    let mut q: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..n).map(|_| normal(rng) as f64).collect())
        .collect();
    for i in 0..k {
        for j in 0..i {
            let dot: f64 = (0..n).map(|r| q[i][r] * q[j][r]).sum();
            for r in 0..n {
                q[i][r] -= dot * q[j][r];
            }
        }
        let norm = q[i].iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
        q[i].iter_mut().for_each(|x| *x /= norm);
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = if rows >= cols { q[c][r] } else { q[r][c] };
            out[r * cols + c] = (v * gain as f64) as f32;
        }
    }
    out
}

fn linear(d_in: usize, d_out: usize, gain: f32, rng: &mut impl Rng, device: &Device) -> Linear {
    // burn's Linear weight is [d_in, d_out].
    let w = orthogonal(d_in, d_out, gain, rng);
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

/// A NoisyLinear layer (Fortunato et al. 2018) with factorized Gaussian noise:
/// W = μ_W + σ_W ⊙ (f(ε_in) f(ε_out)ᵀ), b = μ_b + σ_b ⊙ f(ε_out), f(x) = sign(x)·√|x|.
#[derive(Module, Debug)]
pub struct NoisyLinear {
    pub weight_mu: Param<Tensor<2>>,
    pub weight_sigma: Param<Tensor<2>>,
    pub bias_mu: Param<Tensor<1>>,
    pub bias_sigma: Param<Tensor<1>>,
}

/// The noise of one NoisyLinear layer: f(ε_in), f(ε_out).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LayerNoise {
    pub eps_in: Vec<f32>,
    pub eps_out: Vec<f32>,
}

impl NoisyLinear {
    fn new(d_in: usize, d_out: usize, rng: &mut impl Rng, device: &Device) -> Self {
        let bound = 1.0 / (d_in as f32).sqrt();
        let sigma0 = 0.5 / (d_in as f32).sqrt();
        let mu: Vec<f32> = (0..d_in * d_out)
            .map(|_| rng.random_range(-bound..bound))
            .collect();
        let bmu: Vec<f32> = (0..d_out)
            .map(|_| rng.random_range(-bound..bound))
            .collect();
        let t2 = |v: Vec<f32>| {
            Param::from_tensor(Tensor::from_data(TensorData::new(v, [d_in, d_out]), device))
        };
        let t1 = |v: Vec<f32>| {
            Param::from_tensor(Tensor::from_data(TensorData::new(v, [d_out]), device))
        };
        Self {
            weight_mu: t2(mu),
            weight_sigma: t2(vec![sigma0; d_in * d_out]),
            bias_mu: t1(bmu),
            bias_sigma: t1(vec![sigma0; d_out]),
        }
    }

    /// The layer on a batch, tanh after it when `tanh`.
    fn forward(&self, x: Tensor<2>, noise: &LayerNoise, tanh: bool) -> Tensor<2> {
        let device = x.device();
        let [d_in, d_out] = self.weight_mu.dims();
        let ein = Tensor::<2>::from_data(TensorData::new(noise.eps_in.clone(), [d_in, 1]), &device);
        let eout =
            Tensor::<2>::from_data(TensorData::new(noise.eps_out.clone(), [1, d_out]), &device);
        let w = self.weight_mu.val() + self.weight_sigma.val() * ein.matmul(eout.clone());
        let b = self.bias_mu.val() + self.bias_sigma.val() * eout.squeeze_dim::<1>(0);
        dense(x, w, b, tanh)
    }

    pub fn sample_noise(&self, rng: &mut impl Rng) -> LayerNoise {
        let [d_in, d_out] = self.weight_mu.dims();
        let f = |x: f32| x.signum() * x.abs().sqrt();
        LayerNoise {
            eps_in: (0..d_in).map(|_| f(normal(rng))).collect(),
            eps_out: (0..d_out).map(|_| f(normal(rng))).collect(),
        }
    }
}

pub use super::fused::gaussian::HALF_LOG_2PI;
use crate::env::microrts_space::{ACTION_COMPONENTS, MASK_DIM};

/// What the policy outputs for a batch (short-lived; never stored).
#[allow(clippy::large_enum_variant)]
pub enum PolicyHead {
    /// Logits over the actions, `[B, n]` (log-probabilities up to each row's log-sum-exp).
    Categorical(Tensor<2>),
    /// Mean `[B, A]` and log-std `[A]`.
    Gaussian { mean: Tensor<2>, log_std: Tensor<1> },
}

/// The action-space kind a model was built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ActionKind {
    Discrete(usize),
    Continuous(usize),
    /// One masked categorical per component of every cell of a `height × width` map
    /// (microRTS, 7 components per cell): the gridnet policy (`ppo::gridnet`), not this MLP.
    Gridnet {
        height: usize,
        width: usize,
    },
}

impl ActionKind {
    /// Numbers per action as the buffer stores them.
    pub fn act_dim(&self) -> usize {
        match *self {
            ActionKind::Discrete(_) => 1,
            ActionKind::Continuous(a) => a,
            ActionKind::Gridnet { height, width } => height * width * ACTION_COMPONENTS.len(),
        }
    }

    /// Action-mask entries per sample (0: the policy takes no mask).
    pub fn mask_dim(&self) -> usize {
        match *self {
            ActionKind::Gridnet { height, width } => height * width * MASK_DIM,
            _ => 0,
        }
    }
}

#[derive(Module, Debug)]
pub struct ActorCritic {
    pub actor: Vec<Linear>,
    pub actor_noisy: Vec<NoisyLinear>,
    pub critic: Vec<Linear>,
    /// State-independent log-std (Gaussian policies only).
    pub log_std: Option<Param<Tensor<1>>>,
}

impl ActorCritic {
    /// CleanRL's initialization: hidden layers orthogonal with gain √2, the actor's output
    /// with 0.01, the critic's with 1; zero biases; log-std 0.
    pub fn new(
        obs_dim: usize,
        action: ActionKind,
        hidden: usize,
        layers: usize,
        noisy: bool,
        seed: u64,
        device: &Device,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_AC7C_121C);
        let out = match action {
            ActionKind::Discrete(n) => n,
            ActionKind::Continuous(a) => a,
            ActionKind::Gridnet { .. } => unreachable!("the gridnet policy is not an MLP"),
        };
        let sqrt2 = std::f32::consts::SQRT_2;
        let mlp = |out_dim: usize, out_gain: f32, with_out: bool, rng: &mut ChaCha8Rng| {
            let mut v = Vec::new();
            let mut d = obs_dim;
            for _ in 0..layers {
                v.push(linear(d, hidden, sqrt2, rng, device));
                d = hidden;
            }
            if with_out {
                v.push(linear(d, out_dim, out_gain, rng, device));
            }
            v
        };
        let critic = mlp(1, 1.0, true, &mut rng);
        // With noisy layers, the actor's MLP ends in hidden units and two NoisyLinear layers
        // (hidden → hidden → out) follow it.
        let actor = mlp(out, 0.01, !noisy, &mut rng);
        let actor_noisy = if noisy {
            vec![
                NoisyLinear::new(hidden, hidden, &mut rng, device),
                NoisyLinear::new(hidden, out, &mut rng, device),
            ]
        } else {
            vec![]
        };
        let log_std = match action {
            ActionKind::Continuous(a) => Some(Param::from_tensor(Tensor::zeros([a], device))),
            ActionKind::Discrete(_) | ActionKind::Gridnet { .. } => None,
        };
        Self {
            actor,
            actor_noisy,
            critic,
            log_std,
        }
    }

    /// A network without layers (a placeholder while the real one is moved, e.g. into an
    /// optimizer step).
    pub fn empty() -> Self {
        Self {
            actor: vec![],
            actor_noisy: vec![],
            critic: vec![],
            log_std: None,
        }
    }

    /// The layers in turn, tanh after each but the last (and after the last if `tanh_last`),
    /// each one fused operation (`ppo::fused::dense`).
    fn mlp(layers: &[Linear], x: Tensor<2>, tanh_last: bool) -> Tensor<2> {
        let n = layers.len();
        let mut h = x;
        for (i, l) in layers.iter().enumerate() {
            let b = l.bias.as_ref().expect("pgae's layers have biases").val();
            h = dense(h, l.weight.val(), b, i + 1 < n || tanh_last);
        }
        h
    }

    /// V(s) for a batch, `[B]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        Self::mlp(&self.critic, obs, false).squeeze_dim::<1>(1)
    }

    /// The policy head for a batch. `noise` must hold one entry per NoisyLinear layer.
    pub fn policy(&self, obs: Tensor<2>, noise: &[LayerNoise], action: ActionKind) -> PolicyHead {
        let mut h = Self::mlp(&self.actor, obs, !self.actor_noisy.is_empty());
        let n = self.actor_noisy.len();
        for (i, (layer, eps)) in self.actor_noisy.iter().zip(noise).enumerate() {
            h = layer.forward(h, eps, i + 1 < n);
        }
        match action {
            ActionKind::Discrete(_) | ActionKind::Gridnet { .. } => PolicyHead::Categorical(h),
            ActionKind::Continuous(_) => PolicyHead::Gaussian {
                mean: h,
                log_std: self
                    .log_std
                    .as_ref()
                    .expect("Gaussian policy has a log-std")
                    .val(),
            },
        }
    }

    pub fn sample_noise(&self, rng: &mut impl Rng) -> Vec<LayerNoise> {
        self.actor_noisy
            .iter()
            .map(|l| l.sample_noise(rng))
            .collect()
    }
}

/// log π(a|s) and the entropy of the policy head, both `[B]`. `actions` is `[B, A]` for
/// Gaussian heads and `[B, 1]` (indices as floats) for categorical ones.
pub fn log_prob_entropy(head: PolicyHead, actions: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
    match head {
        #[cfg(not(target_arch = "wasm32"))]
        PolicyHead::Categorical(logits) if super::fused::is_flex(&logits.device()) => {
            // Two fused operations straight from the logits.
            super::fused::categorical::categorical_log_prob_entropy(logits, actions)
        }
        PolicyHead::Categorical(logits) => categorical_log_prob_entropy_composed(logits, actions),
        PolicyHead::Gaussian { mean, log_std } if super::fused::is_flex(&mean.device()) => {
            // One fused operation for the density; the entropy depends on log σ only.
            let [b, a] = mean.dims();
            let ent = log_std
                .clone()
                .sum()
                .add_scalar(a as f32 * (0.5 + HALF_LOG_2PI))
                .expand([b]);
            (
                super::fused::gaussian::gaussian_log_prob(mean, log_std, actions),
                ent,
            )
        }
        PolicyHead::Gaussian { mean, log_std } => {
            gaussian_log_prob_entropy_composed(mean, log_std, actions)
        }
    }
}

/// The categorical head's log-probability and entropy from burn's own operations (non-Flex
/// devices, and the reference the fused `ppo::fused::categorical` is tested against).
pub fn categorical_log_prob_entropy_composed(
    logits: Tensor<2>,
    actions: Tensor<2>,
) -> (Tensor<1>, Tensor<1>) {
    let logp = log_softmax(logits, 1);
    let idx = actions.int();
    let lp = logp.clone().gather(1, idx).squeeze_dim::<1>(1);
    let ent = (logp.clone().exp() * logp)
        .sum_dim(1)
        .squeeze_dim::<1>(1)
        .neg();
    (lp, ent)
}

/// The Gaussian head's log-density and entropy from burn's own operations (non-Flex devices,
/// and the reference the fused `ppo::fused::gaussian` is tested and benchmarked against).
pub fn gaussian_log_prob_entropy_composed(
    mean: Tensor<2>,
    log_std: Tensor<1>,
    actions: Tensor<2>,
) -> (Tensor<1>, Tensor<1>) {
    let [b, a] = mean.dims();
    let log_std = log_std.unsqueeze_dim::<2>(0).expand([b, a]);
    let z = (actions - mean) / log_std.clone().exp();
    let lp = (z.powi_scalar(2).mul_scalar(-0.5) - log_std.clone()).sub_scalar(HALF_LOG_2PI);
    let ent = log_std.add_scalar(0.5 + HALF_LOG_2PI);
    (
        lp.sum_dim(1).squeeze_dim::<1>(1),
        ent.sum_dim(1).squeeze_dim::<1>(1),
    )
}

/// An MLP from burn's own layers (`Linear::forward`, then `tanh`) as pgae composed it before
/// the fused `ppo::fused::dense`: the baseline of `cargo bench --bench update`.
pub fn mlp_composed(layers: &[Linear], x: Tensor<2>, tanh_last: bool) -> Tensor<2> {
    let n = layers.len();
    let mut h = x;
    for (i, l) in layers.iter().enumerate() {
        h = l.forward(h);
        if i + 1 < n || tanh_last {
            h = h.tanh();
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::super::fused::vals;
    use super::*;

    #[test]
    fn orthogonal_columns_are_orthonormal() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for (r, c) in [(8, 3), (3, 8), (5, 5)] {
            let m = orthogonal(r, c, 2.0, &mut rng);
            // Gram matrix of the shorter side = gain² · I.
            type At = fn(&[f32], usize, usize, usize) -> f32;
            let (n, k, at): (usize, usize, At) = if r >= c {
                (r, c, |m, i, j, c| m[i * c + j])
            } else {
                (c, r, |m, i, j, c| m[j * c + i])
            };
            for a in 0..k {
                for b in 0..k {
                    let dot: f32 = (0..n).map(|i| at(&m, i, a, c) * at(&m, i, b, c)).sum();
                    let want = if a == b { 4.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-4, "{r}x{c}: ({a},{b}) = {dot}");
                }
            }
        }
    }

    /// The fused Gaussian log-density and entropy against the composed form, values and
    /// gradients (mean and log σ), on the autodiff Flex device.
    #[test]
    fn fused_gaussian_head_matches_the_composed_one() {
        let device = Device::flex().autodiff();
        let (b, a) = (6, 3);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut v = |n: usize| -> Vec<f32> { (0..n).map(|_| normal(&mut rng)).collect() };
        let (mv, lv, av) = (v(b * a), v(a), v(b * a));
        let run = |fused: bool| {
            let mean =
                Tensor::<2>::from_data(TensorData::new(mv.clone(), [b, a]), &device).require_grad();
            let ls =
                Tensor::<1>::from_data(TensorData::new(lv.clone(), [a]), &device).require_grad();
            let act = Tensor::<2>::from_data(TensorData::new(av.clone(), [b, a]), &device);
            let (lp, ent) = if fused {
                log_prob_entropy(
                    PolicyHead::Gaussian {
                        mean: mean.clone(),
                        log_std: ls.clone(),
                    },
                    act,
                )
            } else {
                gaussian_log_prob_entropy_composed(mean.clone(), ls.clone(), act)
            };
            let w = Tensor::<1>::from_data(
                TensorData::new((0..b).map(|i| i as f32 - 2.0).collect::<Vec<f32>>(), [b]),
                &device,
            );
            let (lpv, entv) = (vals(lp.clone().detach()), vals(ent.clone().detach()));
            let g = ((lp + ent * 0.5) * w).sum().backward();
            [
                lpv,
                entv,
                vals(mean.grad(&g).unwrap()),
                vals(ls.grad(&g).unwrap()),
            ]
        };
        let (f, c) = (run(true), run(false));
        for k in 0..4 {
            assert_eq!(f[k].len(), c[k].len());
            for (x, y) in f[k].iter().zip(&c[k]) {
                assert!(
                    (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                    "part {k}: {:?} vs {:?}",
                    f[k],
                    c[k]
                );
            }
        }
    }
}
