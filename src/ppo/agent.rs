//! The learner: the actor-critic on burn's autodiff device, Adam, acting on the validation
//! copy of the model (no autodiff graph), and one minibatch step of PPO.

use super::loss::{LossCoefs, LossOutput, ppo_loss};
use super::model::{ActionKind, ActorCritic, LayerNoise, PolicyHead, log_prob_entropy, normal};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams};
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

pub struct Agent {
    pub model: ActorCritic,
    optim: burn::optim::ModuleOptimizer,
    valid: ActorCritic,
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
        let model = ActorCritic::new(obs_dim, kind, hidden, layers, noisy, seed, &train_device);
        let optim = AdamConfig::new().with_epsilon(1e-5).init();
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

    fn t1(&self, v: &[f32]) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), &self.train_device)
    }

    pub fn act_dim(&self) -> usize {
        match self.kind {
            ActionKind::Discrete(_) => 1,
            ActionKind::Continuous(a) => a,
        }
    }

    /// Draws new NoisyLinear noise (once per rollout).
    pub fn resample_noise(&mut self, rng: &mut impl Rng) {
        self.noise = self.model.sample_noise(rng);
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
    /// (`rows × act_dim`, indices as floats for Discrete) and their log-probabilities.
    /// `deterministic` takes the mode (argmax / mean) instead.
    pub fn act(
        &self,
        obs: &[f32],
        rng: &mut impl Rng,
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let x = self.t2(obs, self.obs_dim, false);
        let rows = obs.len() / self.obs_dim;
        match self.valid.policy(x, &self.noise, self.kind) {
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
                let half_log_2pi = 0.5 * (2.0 * std::f32::consts::PI).ln();
                let mut actions = Vec::with_capacity(rows * a);
                let mut lps = Vec::with_capacity(rows);
                for r in 0..rows {
                    let mut lp = 0.0;
                    for j in 0..a {
                        let z = if deterministic { 0.0 } else { normal(rng) };
                        let act = mean[r * a + j] + log_std[j].exp() * z;
                        actions.push(act);
                        lp += -0.5 * z * z - log_std[j] - half_log_2pi;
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
        Self::vec1(self.valid.value(self.t2(obs, self.obs_dim, false)))
    }

    /// log π(a|s) under the current policy (for `recompute_logprob`).
    pub fn log_probs(&self, obs: &[f32], actions: &[f32]) -> Vec<f32> {
        if obs.is_empty() {
            return vec![];
        }
        let head = self
            .valid
            .policy(self.t2(obs, self.obs_dim, false), &self.noise, self.kind);
        let (lp, _) = log_prob_entropy(head, self.t2(actions, self.act_dim(), false));
        Self::vec1(lp)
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
        let obs = self.t2(&gather(&batch.obs, d), d, true);
        let actions = self.t2(&gather(&batch.actions, a), a, true);
        let head = self.model.policy(obs.clone(), &self.noise, self.kind);
        let (new_lp, entropy) = log_prob_entropy(head, actions);
        let new_v = self.model.value(obs);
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
            self.t1(&gather(&batch.old_logprob, 1)),
            self.t1(&adv),
            self.t1(&gather(&batch.returns, 1)),
            self.t1(&gather(&batch.old_values, 1)),
            coefs,
        );
        if !loss_value.is_finite() {
            return None;
        }
        let mut grads = GradientsParams::from_grads(loss.backward(), &self.model);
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
        self.model = self.optim.step(lr as f64, self.model.clone(), grads);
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
        let m = self
            .model
            .clone()
            .into_record()
            .into_bytes()
            .map_err(|e| e.to_string())?;
        let o = self.optim.into_bytes().map_err(|e| e.to_string())?;
        Ok((m.to_vec(), o.to_vec()))
    }

    /// Loads what [`Agent::to_bytes`] wrote into an agent built with the same shapes.
    pub fn load_bytes(&mut self, model: &[u8], optim: &[u8]) -> Result<(), String> {
        let rec = burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(
            model.to_vec(),
        ))
        .map_err(|e| format!("model weights: {e}"))?;
        let m = self
            .model
            .clone()
            .try_load_record(rec)
            .map_err(|e| format!("model weights: {e}"))?;
        let fresh = AdamConfig::new().with_epsilon(1e-5).init();
        let o = fresh
            .from_bytes(burn::tensor::Bytes::from_bytes_vec(optim.to_vec()))
            .map_err(|e| format!("optimizer state: {e}"))?;
        self.model = m;
        self.optim = o;
        self.sync();
        Ok(())
    }
}
