//! The policy interface the learner ([`super::Agent`]) talks to: acting, values, and the terms
//! a PPO step differentiates, each on rows of flat observations. Each network owns how its
//! head samples: the MLP actor-critic (categorical or Gaussian head) and, natively, the
//! gridnet (masked multi-discrete head per cell).

use super::fused::log_softmax_row;
#[cfg(not(target_arch = "wasm32"))]
use super::gridnet::{Gridnet, masked_log_prob_entropy, sample_masked};
use super::model::{
    ActionKind, ActorCritic, HALF_LOG_2PI, LayerNoise, PolicyHead, log_prob_entropy, normal,
};
#[cfg(not(target_arch = "wasm32"))]
use crate::env::microrts_space::{MASK_DIM, OBS_CHANNELS};
use burn::prelude::*;
use rand::{Rng, RngCore};

/// What a call needs besides the network and the data: where tensors go, the spaces, and the
/// NoisyLinear noise of the current rollout (empty for the gridnet).
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    pub device: &'a Device,
    pub obs_dim: usize,
    pub kind: ActionKind,
    pub noise: &'a [LayerNoise],
}

impl Ctx<'_> {
    fn rows(&self, obs: &[f32]) -> usize {
        obs.len() / self.obs_dim
    }

    /// `v` as a `[rows, cols]` tensor on the call's device.
    pub fn t2(&self, v: &[f32], cols: usize) -> Tensor<2> {
        Tensor::from_data(
            TensorData::new(v.to_vec(), [v.len() / cols, cols]),
            self.device,
        )
    }
}

/// The minibatch terms a PPO step differentiates: log π(a|s), the entropy, V(s), each `[B]`.
pub struct TrainTerms {
    pub log_prob: Tensor<1>,
    pub entropy: Tensor<1>,
    pub value: Tensor<1>,
}

/// A network the learner trains. `obs` holds `rows × obs_dim` values, `actions` `rows ×
/// act_dim` (indices as floats for discrete and grid actions), `masks` `rows × mask_dim`
/// bytes (1 valid; empty for policies without masks).
pub trait Policy {
    /// Samples actions (or takes the mode when `deterministic`) and their log-probabilities.
    /// `masks: None` means every value is valid.
    fn act(
        &self,
        cx: Ctx,
        obs: &[f32],
        masks: Option<&[u8]>,
        rng: &mut dyn RngCore,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>);

    /// V(s) per row.
    fn values(&self, cx: Ctx, obs: &[f32]) -> Vec<f32>;

    /// log π(a|s) per row under this network.
    fn log_probs(&self, cx: Ctx, obs: &[f32], actions: &[f32], masks: &[u8]) -> Vec<f32>;

    /// The differentiable terms of a minibatch (on the autodiff device of `cx`).
    fn train_terms(&self, cx: Ctx, obs: &[f32], actions: &[f32], masks: &[u8]) -> TrainTerms;
}

pub(crate) fn vec2(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor")
}

pub(crate) fn vec1(t: Tensor<1>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor")
}

/// Actions (indices as floats) and their log-probabilities for `rows` rows of `logits`
/// (`rows × n`): the mode when `deterministic`, else one uniform draw per row.
fn sample_categorical(
    logits: &[f32],
    n: usize,
    rows: usize,
    rng: &mut dyn RngCore,
    deterministic: bool,
) -> (Vec<f32>, Vec<f32>) {
    let mut actions = Vec::with_capacity(rows);
    let mut lps = Vec::with_capacity(rows);
    let mut row = vec![0f32; n];
    for r in 0..rows {
        // The row's log-probabilities (the head holds logits).
        log_softmax_row(&logits[r * n..(r + 1) * n], &mut row);
        let a = if deterministic {
            row.iter()
                .enumerate()
                .fold(0, |best, (i, v)| if *v > row[best] { i } else { best })
        } else {
            let u: f32 = rng.random();
            let mut acc = 0.0;
            let mut pick = n - 1;
            for (i, lp) in row.iter().enumerate() {
                acc += lp.exp();
                if u < acc {
                    pick = i;
                    break;
                }
            }
            pick
        };
        actions.push(a as f32);
        lps.push(row[a]);
    }
    (actions, lps)
}

/// Actions and log-densities for `rows` rows of Gaussian means (`rows × a`, `a` = the
/// log-std's length): the mean when `deterministic`.
fn sample_gaussian(
    mean: &[f32],
    log_std: &[f32],
    rows: usize,
    mut rng: &mut dyn RngCore,
    deterministic: bool,
) -> (Vec<f32>, Vec<f32>) {
    let a = log_std.len();
    let mut actions = Vec::with_capacity(rows * a);
    let mut lps = Vec::with_capacity(rows);
    for r in 0..rows {
        let mut lp = 0.0;
        for j in 0..a {
            let z = if deterministic { 0.0 } else { normal(&mut rng) };
            let act = mean[r * a + j] + log_std[j].exp() * z;
            actions.push(act);
            lp += -0.5 * z * z - log_std[j] - HALF_LOG_2PI;
        }
        lps.push(lp);
    }
    (actions, lps)
}

/// The MLP actor-critic's acting copy in host memory (native, Flex devices, no NoisyLinear
/// layers): the weights read once per update ([`super::Agent::sync`]), then each rollout
/// step's actions and values straight from them with the Flex layer's own kernel
/// (`fused::dense::dense_rows`), without a tensor, a dispatch or an allocation per layer.
/// Same numbers as [`ActorCritic`]'s `act` and `values` on Flex, bit for bit (tested).
#[cfg(not(target_arch = "wasm32"))]
pub struct HostMlp {
    actor: Vec<HostLayer>,
    critic: Vec<HostLayer>,
    log_std: Option<Vec<f32>>,
    kind: ActionKind,
}

#[cfg(not(target_arch = "wasm32"))]
struct HostLayer {
    w: Vec<f32>,
    b: Vec<f32>,
    inputs: usize,
}

#[cfg(not(target_arch = "wasm32"))]
impl HostMlp {
    /// The copy of `m`, or `None` where it does not apply (NoisyLinear layers, a gridnet
    /// action space, a device other than Flex).
    pub fn new(m: &ActorCritic, kind: ActionKind, device: &Device) -> Option<Self> {
        if !m.actor_noisy.is_empty()
            || matches!(kind, ActionKind::Gridnet { .. })
            || !super::fused::is_flex(device)
        {
            return None;
        }
        let layers = |ls: &[burn::nn::Linear]| -> Option<Vec<HostLayer>> {
            ls.iter()
                .map(|l| {
                    let inputs = l.weight.dims()[0];
                    Some(HostLayer {
                        w: vec2(l.weight.val()),
                        b: vec1(l.bias.as_ref()?.val()),
                        inputs,
                    })
                })
                .collect()
        };
        Some(Self {
            actor: layers(&m.actor)?,
            critic: layers(&m.critic)?,
            log_std: m.log_std.as_ref().map(|p| vec1(p.val())),
            kind,
        })
    }

    /// The layers in turn on `rows` rows, tanh after each but the last (as `ActorCritic::mlp`).
    fn forward(layers: &[HostLayer], obs: &[f32], rows: usize) -> Vec<f32> {
        let n = layers.len();
        let mut h = obs.to_vec();
        for (i, l) in layers.iter().enumerate() {
            h = super::fused::dense::dense_rows(&h, rows, l.inputs, &l.w, &l.b, i + 1 < n);
        }
        h
    }

    /// As [`Policy::act`] for the MLP.
    pub fn act(
        &self,
        obs: &[f32],
        rng: &mut dyn RngCore,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let d = self.actor[0].inputs;
        let rows = obs.len() / d;
        let out = Self::forward(&self.actor, obs, rows);
        match (self.kind, &self.log_std) {
            (ActionKind::Continuous(_), Some(log_std)) => {
                sample_gaussian(&out, log_std, rows, rng, deterministic)
            }
            _ => {
                let n = out.len() / rows.max(1);
                sample_categorical(&out, n, rows, rng, deterministic)
            }
        }
    }

    /// As [`Policy::values`] for the MLP.
    pub fn values(&self, obs: &[f32]) -> Vec<f32> {
        let rows = obs.len() / self.critic[0].inputs;
        Self::forward(&self.critic, obs, rows)
    }
}

impl Policy for ActorCritic {
    fn act(
        &self,
        cx: Ctx,
        obs: &[f32],
        _masks: Option<&[u8]>,
        rng: &mut dyn RngCore,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let rows = cx.rows(obs);
        match self.policy(cx.t2(obs, cx.obs_dim), cx.noise, cx.kind) {
            PolicyHead::Categorical(logits) => {
                let n = logits.dims()[1];
                sample_categorical(&vec2(logits), n, rows, rng, deterministic)
            }
            PolicyHead::Gaussian { mean, log_std } => {
                sample_gaussian(&vec2(mean), &vec1(log_std), rows, rng, deterministic)
            }
        }
    }

    fn values(&self, cx: Ctx, obs: &[f32]) -> Vec<f32> {
        vec1(self.value(cx.t2(obs, cx.obs_dim)))
    }

    fn log_probs(&self, cx: Ctx, obs: &[f32], actions: &[f32], _masks: &[u8]) -> Vec<f32> {
        let head = self.policy(cx.t2(obs, cx.obs_dim), cx.noise, cx.kind);
        let (lp, _) = log_prob_entropy(head, cx.t2(actions, cx.kind.act_dim()));
        vec1(lp)
    }

    fn train_terms(&self, cx: Ctx, obs: &[f32], actions: &[f32], _masks: &[u8]) -> TrainTerms {
        let obs = cx.t2(obs, cx.obs_dim);
        let head = self.policy(obs.clone(), cx.noise, cx.kind);
        let (log_prob, entropy) = log_prob_entropy(head, cx.t2(actions, cx.kind.act_dim()));
        TrainTerms {
            log_prob,
            entropy,
            value: self.value(obs),
        }
    }
}

/// Rows per forward pass of the gridnet outside training (bounds the activations' memory).
#[cfg(not(target_arch = "wasm32"))]
const GRID_CHUNK: usize = 256;

#[cfg(not(target_arch = "wasm32"))]
impl Ctx<'_> {
    /// `v` as `[rows, H, W, 27]` observations.
    fn t4(&self, v: &[f32]) -> Tensor<4> {
        let ActionKind::Gridnet { height, width } = self.kind else {
            unreachable!("grid observations for a gridnet policy only")
        };
        Tensor::from_data(
            TensorData::new(v.to_vec(), [self.rows(v), height, width, OBS_CHANNELS]),
            self.device,
        )
    }

    /// Masks as the 0/1 floats and actions as the integers the gridnet loss takes.
    fn grid_targets(&self, masks: &[u8], actions: &[f32]) -> (Tensor<3>, Tensor<3, Int>) {
        let cells = self.kind.mask_dim() / MASK_DIM;
        let rows = actions.len() / self.kind.act_dim();
        let m: Vec<f32> = masks.iter().map(|x| *x as f32).collect();
        let a: Vec<i32> = actions.iter().map(|x| *x as i32).collect();
        (
            Tensor::from_data(TensorData::new(m, [rows, cells, MASK_DIM]), self.device),
            Tensor::from_data(TensorData::new(a, [rows, cells, 7]), self.device),
        )
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Policy for Gridnet {
    fn act(
        &self,
        cx: Ctx,
        obs: &[f32],
        masks: Option<&[u8]>,
        mut rng: &mut dyn RngCore,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let (rows, md, a, d) = (
            cx.rows(obs),
            cx.kind.mask_dim(),
            cx.kind.act_dim(),
            cx.obs_dim,
        );
        let all;
        let masks = match masks {
            Some(m) => m,
            None => {
                all = vec![1u8; rows * md];
                &all
            }
        };
        let mut actions = vec![0f32; rows * a];
        let mut lps = Vec::with_capacity(rows);
        for r0 in (0..rows).step_by(GRID_CHUNK) {
            let r1 = (r0 + GRID_CHUNK).min(rows);
            let (logits, _) = self.forward(cx.t4(&obs[r0 * d..r1 * d]));
            let logits = logits
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .expect("f32 tensor");
            for r in r0..r1 {
                let lp = sample_masked(
                    &logits[(r - r0) * md..][..md],
                    &masks[r * md..][..md],
                    &mut rng,
                    deterministic,
                    &mut actions[r * a..][..a],
                );
                lps.push(lp as f32);
            }
        }
        (actions, lps)
    }

    fn values(&self, cx: Ctx, obs: &[f32]) -> Vec<f32> {
        obs.chunks(GRID_CHUNK * cx.obs_dim)
            .flat_map(|c| vec1(self.value(cx.t4(c))))
            .collect()
    }

    fn log_probs(&self, cx: Ctx, obs: &[f32], actions: &[f32], masks: &[u8]) -> Vec<f32> {
        let (d, a, md) = (cx.obs_dim, cx.kind.act_dim(), cx.kind.mask_dim());
        let rows = cx.rows(obs);
        let mut out = Vec::with_capacity(rows);
        for r0 in (0..rows).step_by(GRID_CHUNK) {
            let r1 = (r0 + GRID_CHUNK).min(rows);
            let (logits, _) = self.forward(cx.t4(&obs[r0 * d..r1 * d]));
            let (m, acts) = cx.grid_targets(&masks[r0 * md..r1 * md], &actions[r0 * a..r1 * a]);
            let (lp, _) = masked_log_prob_entropy(logits, m, acts);
            out.extend(vec1(lp));
        }
        out
    }

    fn train_terms(&self, cx: Ctx, obs: &[f32], actions: &[f32], masks: &[u8]) -> TrainTerms {
        let (logits, value) = self.forward(cx.t4(obs));
        let (m, acts) = cx.grid_targets(masks, actions);
        let (log_prob, entropy) = masked_log_prob_entropy(logits, m, acts);
        TrainTerms {
            log_prob,
            entropy,
            value,
        }
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The host acting copy against the tensor path it replaces, bit for bit: actions,
    /// log-probabilities and values, sampled and deterministic, on a categorical and a
    /// Gaussian head, one row and a batch. And where it must not apply, it does not.
    #[test]
    fn the_host_copy_acts_as_the_tensor_path_does() {
        let device = Device::flex();
        for (kind, obs_dim) in [
            (ActionKind::Discrete(3), 4),
            (ActionKind::Continuous(2), 11),
        ] {
            let m = ActorCritic::new(obs_dim, kind, 64, 2, false, 7, &device);
            let host = HostMlp::new(&m, kind, &device).expect("applies to a plain MLP");
            let cx = Ctx {
                device: &device,
                obs_dim,
                kind,
                noise: &[],
            };
            for rows in [1, 8, 33] {
                let obs: Vec<f32> = (0..rows * obs_dim)
                    .map(|i| ((i * 29 % 17) as f32 - 8.0) * 0.37)
                    .collect();
                for deterministic in [false, true] {
                    let (mut r1, mut r2) =
                        (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
                    let want = m.act(cx, &obs, None, &mut r1, deterministic);
                    let got = host.act(&obs, &mut r2, deterministic);
                    assert_eq!(
                        (bits(&got.0), bits(&got.1)),
                        (bits(&want.0), bits(&want.1)),
                        "{kind:?}, {rows} rows, deterministic {deterministic}"
                    );
                }
                assert_eq!(bits(&host.values(&obs)), bits(&m.values(cx, &obs)));
            }
        }
        let noisy = ActorCritic::new(4, ActionKind::Discrete(2), 64, 2, true, 7, &device);
        assert!(HostMlp::new(&noisy, ActionKind::Discrete(2), &device).is_none());
        #[cfg(feature = "ndarray")]
        {
            let nd = crate::ppo::DeviceKind::Ndarray.device().unwrap();
            let plain = ActorCritic::new(4, ActionKind::Discrete(2), 64, 2, false, 7, &nd);
            assert!(HostMlp::new(&plain, ActionKind::Discrete(2), &nd).is_none());
        }
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }
}
