//! The learner: the actor-critic on burn's autodiff device, Adam, acting on the validation
//! copy of the model (no autodiff graph), and one minibatch step of PPO.

use super::adam::FusedAdam;
#[cfg(not(target_arch = "wasm32"))]
use super::gridnet::{CELL_LOGITS, Gridnet, masked_log_prob_entropy, sample_masked};
use super::loss::{LossCoefs, LossOutput, LossTargets, ppo_loss};
use super::model::{
    ActionKind, ActorCritic, HALF_LOG_2PI, LayerNoise, PolicyHead, log_prob_entropy, normal,
};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::Rng;

/// Which burn device runs the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(not(target_arch = "wasm32"), derive(clap::ValueEnum))]
pub enum DeviceKind {
    /// burn's pure-Rust CPU backend (the successor of burn-ndarray).
    #[default]
    Flex,
    /// The deprecated burn-ndarray backend (cargo feature `ndarray`).
    Ndarray,
    /// burn's wgpu backend (cargo feature `wgpu`, native): the default GPU through Vulkan, Metal
    /// or DX12 (`CUBECL_WGPU_DEFAULT_DEVICE` picks another, e.g. `Cpu` for Mesa's lavapipe).
    /// pgae's fused MLP operations are Flex-only: here the model runs on burn's composed ops.
    Wgpu,
}

impl DeviceKind {
    pub fn device(&self) -> Result<Device, String> {
        match self {
            DeviceKind::Flex => Ok(Device::flex()),
            // Deprecated by burn in favour of flex; offered because users name it.
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            DeviceKind::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            DeviceKind::Ndarray => {
                Err("this build has no ndarray backend; rebuild with `--features ndarray`".into())
            }
            #[cfg(all(feature = "wgpu", not(target_arch = "wasm32")))]
            DeviceKind::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(all(feature = "wgpu", not(target_arch = "wasm32"))))]
            DeviceKind::Wgpu => Err(
                "this build has no wgpu backend; rebuild natively with `--features wgpu`".into(),
            ),
        }
    }
}

/// The batch one update trains on (flat, sample-major).
#[derive(Debug, Clone, Default)]
pub struct TrainBatch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub old_logprob: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub old_values: Vec<f32>,
    /// Action masks (1 valid, 0 not), `mask_dim` bytes per sample; empty without masks.
    pub masks: Vec<u8>,
}

impl TrainBatch {
    pub fn len(&self) -> usize {
        self.old_logprob.len()
    }
    pub fn is_empty(&self) -> bool {
        self.old_logprob.is_empty()
    }
}

/// Numbers from one minibatch step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    pub approx_kl: f32,
    pub clip_fraction: f32,
    pub grad_norm: f32,
}

/// The network an agent trains: the MLP actor-critic, or the gridnet of a masked grid policy.
/// (Two of them live in an agent, so the size difference is no concern.)
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
enum Net {
    Mlp(ActorCritic),
    #[cfg(not(target_arch = "wasm32"))]
    Grid(Gridnet),
}

impl Net {
    fn valid(&self) -> Net {
        match self {
            Net::Mlp(m) => Net::Mlp(m.valid()),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => Net::Grid(g.valid()),
        }
    }

    fn visit<V: ModuleVisitor>(&self, v: &mut V) {
        match self {
            Net::Mlp(m) => m.visit(v),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => g.visit(v),
        }
    }

    fn grads(&self, loss: Tensor<1>) -> GradientsParams {
        match self {
            Net::Mlp(m) => GradientsParams::from_grads(loss.backward(), m),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => GradientsParams::from_grads(loss.backward(), g),
        }
    }

    fn step(self, optim: &mut burn::optim::ModuleOptimizer, lr: f64, g: GradientsParams) -> Net {
        match self {
            Net::Mlp(m) => Net::Mlp(optim.step(lr, m, g)),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(n) => Net::Grid(optim.step(lr, n, g)),
        }
    }

    fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let b = match self {
            Net::Mlp(m) => m.clone().into_record().into_bytes(),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => g.clone().into_record().into_bytes(),
        };
        b.map(|b| b.to_vec()).map_err(|e| e.to_string())
    }

    fn load(&self, rec: burn::store::ModuleRecord) -> Result<Net, String> {
        let e = |e: burn::store::RecordError| format!("model weights: {e}");
        Ok(match self {
            Net::Mlp(m) => Net::Mlp(m.clone().try_load_record(rec).map_err(e)?),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => Net::Grid(g.clone().try_load_record(rec).map_err(e)?),
        })
    }

    fn mlp(&self) -> &ActorCritic {
        match self {
            Net::Mlp(m) => m,
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(_) => unreachable!("the MLP paths are only taken for MLP action kinds"),
        }
    }
}

pub struct Agent {
    model: Net,
    optim: burn::optim::ModuleOptimizer,
    valid: Net,
    pub kind: ActionKind,
    pub obs_dim: usize,
    pub noise: Vec<LayerNoise>,
    device: Device,
    train_device: Device,
}

/// Σ g² over every parameter's gradient, kept on the device until one read at the end.
struct GradSquares<'a> {
    grads: &'a GradientsParams,
    sum: Option<Tensor<1>>,
}

impl ModuleVisitor for GradSquares<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(p.id) {
            let s = g.powi_scalar(2).sum();
            self.sum = Some(match self.sum.take() {
                Some(acc) => acc + s,
                None => s,
            });
        }
    }
}

struct ScaleGrads<'a> {
    grads: &'a mut GradientsParams,
    scale: f32,
}

impl ModuleVisitor for ScaleGrads<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(p.id) {
            self.grads.register(p.id, g.mul_scalar(self.scale));
        }
    }
}

impl Agent {
    pub fn new(
        obs_dim: usize,
        kind: ActionKind,
        hidden: usize,
        layers: usize,
        noisy: bool,
        seed: u64,
        device: DeviceKind,
    ) -> Result<Self, String> {
        let device = device.device()?;
        let train_device = device.clone().autodiff();
        let model = match kind {
            #[cfg(not(target_arch = "wasm32"))]
            ActionKind::Gridnet { height, width } => {
                if noisy {
                    return Err(
                        "noisy = true: the gridnet policy has no NoisyLinear layers; \
                                set noisy = false"
                            .into(),
                    );
                }
                if obs_dim != height * width * super::gridnet::CHANNELS {
                    return Err(format!(
                        "the gridnet policy needs {height}×{width}×{} observations, got {obs_dim} \
                         numbers",
                        super::gridnet::CHANNELS
                    ));
                }
                use rand::SeedableRng;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x05EE_D6A1_D0E7);
                Net::Grid(Gridnet::new(height, width, &mut rng, &train_device))
            }
            #[cfg(target_arch = "wasm32")]
            ActionKind::Gridnet { .. } => {
                return Err("the gridnet policy (microRTS) is not in the browser build".into());
            }
            _ => Net::Mlp(ActorCritic::new(
                obs_dim,
                kind,
                hidden,
                layers,
                noisy,
                seed,
                &train_device,
            )),
        };
        let optim = FusedAdam::init(1e-5);
        let valid = model.valid();
        Ok(Self {
            model,
            optim,
            valid,
            kind,
            obs_dim,
            noise: vec![],
            device,
            train_device,
        })
    }

    fn t2(&self, v: &[f32], cols: usize, train: bool) -> Tensor<2> {
        let d = if train {
            &self.train_device
        } else {
            &self.device
        };
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len() / cols, cols]), d)
    }

    pub fn act_dim(&self) -> usize {
        self.kind.act_dim()
    }

    /// Action-mask bytes per sample (0: this policy takes no masks).
    pub fn mask_dim(&self) -> usize {
        self.kind.mask_dim()
    }

    /// Draws new NoisyLinear noise (once per rollout; the gridnet has none).
    #[cfg_attr(target_arch = "wasm32", allow(irrefutable_let_patterns))]
    pub fn resample_noise(&mut self, rng: &mut impl Rng) {
        if let Net::Mlp(m) = &self.model {
            self.noise = m.sample_noise(rng);
        }
    }

    /// Rows per forward pass of the gridnet outside training (bounds the activations' memory).
    #[cfg(not(target_arch = "wasm32"))]
    const GRID_CHUNK: usize = 256;

    #[cfg(not(target_arch = "wasm32"))]
    fn t4(&self, v: &[f32], train: bool) -> Tensor<4> {
        let ActionKind::Gridnet { height, width } = self.kind else {
            unreachable!()
        };
        let d = if train {
            &self.train_device
        } else {
            &self.device
        };
        let rows = v.len() / self.obs_dim;
        Tensor::from_data(
            TensorData::new(v.to_vec(), [rows, height, width, super::gridnet::CHANNELS]),
            d,
        )
    }

    /// Masks as the 0/1 floats and actions as the integers the gridnet loss takes.
    #[cfg(not(target_arch = "wasm32"))]
    fn grid_targets(
        &self,
        masks: &[u8],
        actions: &[f32],
        train: bool,
    ) -> (Tensor<3>, Tensor<3, Int>) {
        let d = if train {
            &self.train_device
        } else {
            &self.device
        };
        let cells = self.mask_dim() / CELL_LOGITS;
        let rows = actions.len() / self.act_dim();
        let m: Vec<f32> = masks.iter().map(|x| *x as f32).collect();
        let a: Vec<i32> = actions.iter().map(|x| *x as i32).collect();
        (
            Tensor::from_data(TensorData::new(m, [rows, cells, CELL_LOGITS]), d),
            Tensor::from_data(TensorData::new(a, [rows, cells, 7]), d),
        )
    }

    fn vec(t: Tensor<2>) -> Vec<f32> {
        t.into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .expect("f32 tensor")
    }

    fn vec1(t: Tensor<1>) -> Vec<f32> {
        t.into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .expect("f32 tensor")
    }

    /// Samples actions for a batch of observations (`rows × obs_dim`): returns the actions
    /// (`rows × act_dim`, indices as floats for Discrete and grids) and their
    /// log-probabilities. `deterministic` takes the mode (argmax / mean) instead. `masks`
    /// (`rows × mask_dim`, 1 valid) restricts a gridnet policy; without them every value is
    /// valid. Other policies ignore them.
    pub fn act(
        &self,
        obs: &[f32],
        masks: Option<&[u8]>,
        rng: &mut impl Rng,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let rows = obs.len() / self.obs_dim;
        #[cfg(not(target_arch = "wasm32"))]
        if let Net::Grid(g) = &self.valid {
            let md = self.mask_dim();
            let all;
            let masks = match masks {
                Some(m) => m,
                None => {
                    all = vec![1u8; rows * md];
                    &all
                }
            };
            let a = self.act_dim();
            let mut actions = vec![0f32; rows * a];
            let mut lps = Vec::with_capacity(rows);
            for r0 in (0..rows).step_by(Self::GRID_CHUNK) {
                let r1 = (r0 + Self::GRID_CHUNK).min(rows);
                let (logits, _) =
                    g.forward(self.t4(&obs[r0 * self.obs_dim..r1 * self.obs_dim], false));
                let logits: Vec<f32> = logits
                    .into_data()
                    .convert::<f32>()
                    .try_into_vec::<f32>()
                    .expect("f32 tensor");
                for r in r0..r1 {
                    let lp = sample_masked(
                        &logits[(r - r0) * md..][..md],
                        &masks[r * md..][..md],
                        rng,
                        deterministic,
                        &mut actions[r * a..][..a],
                    );
                    lps.push(lp as f32);
                }
            }
            return (actions, lps);
        }
        let _ = masks;
        let x = self.t2(obs, self.obs_dim, false);
        match self.valid.mlp().policy(x, &self.noise, self.kind) {
            PolicyHead::Categorical(logp) => {
                let n = logp.dims()[1];
                let logp = Self::vec(logp);
                let mut actions = Vec::with_capacity(rows);
                let mut lps = Vec::with_capacity(rows);
                for r in 0..rows {
                    let row = &logp[r * n..(r + 1) * n];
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
            PolicyHead::Gaussian { mean, log_std } => {
                let a = mean.dims()[1];
                let mean = Self::vec(mean);
                let log_std = Self::vec1(log_std);
                let mut actions = Vec::with_capacity(rows * a);
                let mut lps = Vec::with_capacity(rows);
                for r in 0..rows {
                    let mut lp = 0.0;
                    for j in 0..a {
                        let z = if deterministic { 0.0 } else { normal(rng) };
                        let act = mean[r * a + j] + log_std[j].exp() * z;
                        actions.push(act);
                        lp += -0.5 * z * z - log_std[j] - HALF_LOG_2PI;
                    }
                    lps.push(lp);
                }
                (actions, lps)
            }
        }
    }

    /// V(s) for `rows × obs_dim` observations, on the validation model.
    pub fn values(&self, obs: &[f32]) -> Vec<f32> {
        if obs.is_empty() {
            return vec![];
        }
        match &self.valid {
            Net::Mlp(m) => Self::vec1(m.value(self.t2(obs, self.obs_dim, false))),
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => obs
                .chunks(Self::GRID_CHUNK * self.obs_dim)
                .flat_map(|c| Self::vec1(g.value(self.t4(c, false))))
                .collect(),
        }
    }

    /// log π(a|s) under the current policy (for `recompute_logprob`); `masks` as in
    /// [`Agent::act`] (`rows × mask_dim`, empty for policies without masks).
    #[cfg_attr(target_arch = "wasm32", allow(unused_variables))]
    pub fn log_probs(&self, obs: &[f32], actions: &[f32], masks: &[u8]) -> Vec<f32> {
        if obs.is_empty() {
            return vec![];
        }
        match &self.valid {
            Net::Mlp(m) => {
                let head = m.policy(self.t2(obs, self.obs_dim, false), &self.noise, self.kind);
                let (lp, _) = log_prob_entropy(head, self.t2(actions, self.act_dim(), false));
                Self::vec1(lp)
            }
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => {
                let (d, a, md) = (self.obs_dim, self.act_dim(), self.mask_dim());
                let rows = obs.len() / d;
                let mut out = Vec::with_capacity(rows);
                for r0 in (0..rows).step_by(Self::GRID_CHUNK) {
                    let r1 = (r0 + Self::GRID_CHUNK).min(rows);
                    let (logits, _) = g.forward(self.t4(&obs[r0 * d..r1 * d], false));
                    let (m, acts) = self.grid_targets(
                        &masks[r0 * md..r1 * md],
                        &actions[r0 * a..r1 * a],
                        false,
                    );
                    let (lp, _) = masked_log_prob_entropy(logits, m, acts);
                    out.extend(Self::vec1(lp));
                }
                out
            }
        }
    }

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
        let d = self.obs_dim;
        let a = self.act_dim();
        let gather = |src: &[f32], w: usize| -> Vec<f32> {
            let mut v = Vec::with_capacity(idx.len() * w);
            for &i in idx {
                v.extend_from_slice(&src[i * w..(i + 1) * w]);
            }
            v
        };
        let mut adv = gather(&batch.advantages, 1);
        // Normalizing needs a spread: a minibatch of one sample keeps its raw advantage
        // (with torch's unbiased std it would become NaN, SB3 #325).
        if norm_adv && adv.len() > 1 {
            let n = adv.len() as f32;
            let mean = adv.iter().sum::<f32>() / n;
            let std = (adv.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / (n - 1.0)).sqrt();
            adv.iter_mut().for_each(|x| *x = (*x - mean) / (std + 1e-8));
        }
        let (new_lp, entropy, new_v) = match &self.model {
            Net::Mlp(m) => {
                let obs = self.t2(&gather(&batch.obs, d), d, true);
                let actions = self.t2(&gather(&batch.actions, a), a, true);
                let head = m.policy(obs.clone(), &self.noise, self.kind);
                let (lp, ent) = log_prob_entropy(head, actions);
                (lp, ent, m.value(obs))
            }
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => {
                let md = self.mask_dim();
                let mut masks = Vec::with_capacity(idx.len() * md);
                for &i in idx {
                    masks.extend_from_slice(&batch.masks[i * md..(i + 1) * md]);
                }
                let (logits, v) = g.forward(self.t4(&gather(&batch.obs, d), true));
                let (m, acts) = self.grid_targets(&masks, &gather(&batch.actions, a), true);
                let (lp, ent) = masked_log_prob_entropy(logits, m, acts);
                (lp, ent, v)
            }
        };
        let LossOutput {
            loss,
            loss_value,
            policy_loss,
            value_loss,
            entropy,
            approx_kl,
            clip_fraction,
        } = ppo_loss(
            new_lp,
            entropy,
            new_v,
            LossTargets {
                old_logprob: &gather(&batch.old_logprob, 1),
                advantages: &adv,
                returns: &gather(&batch.returns, 1),
                old_values: &gather(&batch.old_values, 1),
            },
            coefs,
        );
        if !loss_value.is_finite() {
            return None;
        }
        let mut grads = self.model.grads(loss);
        let mut sq = GradSquares {
            grads: &grads,
            sum: None,
        };
        self.model.visit(&mut sq);
        let grad_norm = sq
            .sum
            .map_or(0.0, |s| (s.into_scalar::<f32>() as f64).sqrt()) as f32;
        if !grad_norm.is_finite() {
            return None;
        }
        if max_grad_norm > 0.0 && grad_norm > max_grad_norm {
            let mut scale = ScaleGrads {
                grads: &mut grads,
                scale: max_grad_norm / (grad_norm + 1e-6),
            };
            self.model.visit(&mut scale);
        }
        self.model = self.model.clone().step(&mut self.optim, lr as f64, grads);
        Some(StepStats {
            policy_loss,
            value_loss,
            entropy,
            approx_kl,
            clip_fraction,
            grad_norm,
        })
    }

    /// Refreshes the acting copy after the parameters changed.
    pub fn sync(&mut self) {
        self.valid = self.model.valid();
    }

    /// Whether every parameter is finite.
    pub fn params_finite(&self) -> bool {
        struct Finite(bool);
        impl ModuleVisitor for Finite {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                let s = p.val().sum().into_scalar::<f32>();
                self.0 &= s.is_finite();
            }
        }
        let mut f = Finite(true);
        self.valid.visit(&mut f);
        f.0
    }

    /// Model and optimizer state as burnpack bytes.
    pub fn to_bytes(&self) -> Result<(Vec<u8>, Vec<u8>), String> {
        let m = self.model.to_bytes()?;
        let o = self.optim.into_bytes().map_err(|e| e.to_string())?;
        Ok((m, o.to_vec()))
    }

    /// Loads what [`Agent::to_bytes`] wrote into an agent built with the same shapes.
    pub fn load_bytes(&mut self, model: &[u8], optim: &[u8]) -> Result<(), String> {
        let rec = burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(
            model.to_vec(),
        ))
        .map_err(|e| format!("model weights: {e}"))?;
        let m = self.model.load(rec)?;
        let fresh = FusedAdam::init(1e-5);
        let o = fresh
            .from_bytes(burn::tensor::Bytes::from_bytes_vec(optim.to_vec()))
            .map_err(|e| format!("optimizer state: {e}"))?;
        self.model = m;
        self.optim = o;
        self.sync();
        Ok(())
    }
}
