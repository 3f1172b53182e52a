//! The learner: the network on burn's autodiff device, Adam, acting on the validation copy
//! of the model (no autodiff graph), and one minibatch step of PPO. What differs between
//! networks (how a head samples, what a step differentiates) is behind [`Policy`].

use super::buffer::TrainBatch;
pub use super::device::DeviceKind;
use super::fused::adam::FusedAdam;
use super::fused::loss::{LossCoefs, LossTargets, ppo_loss};
#[cfg(not(target_arch = "wasm32"))]
use super::gridnet::Gridnet;
use super::model::{ActionKind, ActorCritic, LayerNoise};
#[cfg(not(target_arch = "wasm32"))]
use super::policy::HostMlp;
use super::policy::{Ctx, Policy, TrainTerms};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::Rng;

#[macro_use]
mod net;
mod grads;
mod step;
use grads::*;
use net::Net;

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
    model: Net,
    optim: burn::optim::ModuleOptimizer,
    valid: Net,
    /// `valid`'s weights in host memory, where that applies ([`HostMlp`]): what acting and
    /// values use.
    #[cfg(not(target_arch = "wasm32"))]
    host: Option<HostMlp>,
    pub kind: ActionKind,
    pub obs_dim: usize,
    pub noise: Vec<LayerNoise>,
    device: Device,
    train_device: Device,
    /// Samples per piece of a gridnet minibatch on Flex ([`Agent::minibatch_grads`]).
    piece: usize,
}

/// The gridnet's minibatch piece: small enough that a minibatch of 256 (the benchmark's)
/// splits in two for two threads, large enough that a piece's GEMMs stay efficient.
pub const GRID_PIECE: usize = 128;

/// Runs `f` on one of rayon's worker threads while the calling thread waits, so that the
/// dozens of parallel loops of a gridnet forward and backward pass start from inside the pool:
/// started from an outside thread, each one is handed to the pool and back (a wake-up per
/// operation), and that thread is a third one competing with the pool's two for two cores.
/// Measured (`examples/gridnet_update 8 256 9`, RAYON_NUM_THREADS=2, 6 alternating runs each,
/// medians): 0.2705 → 0.2305 ms per sample; inference of 8 envs 2.90 → 2.73 ms.
fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(not(target_arch = "wasm32"))]
    {
        // Runs `f` on a worker (or right here when this already is one).
        rayon::scope(|_| f())
    }
    #[cfg(target_arch = "wasm32")]
    f()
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
                if obs_dim != height * width * crate::env::microrts_space::OBS_CHANNELS {
                    return Err(format!(
                        "the gridnet policy needs {height}×{width}×{} observations, got {obs_dim} \
                         numbers",
                        crate::env::microrts_space::OBS_CHANNELS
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
        #[cfg(not(target_arch = "wasm32"))]
        let host = valid.host(kind, &device);
        Ok(Self {
            model,
            optim,
            valid,
            #[cfg(not(target_arch = "wasm32"))]
            host,
            kind,
            obs_dim,
            noise: vec![],
            device,
            train_device,
            piece: GRID_PIECE,
        })
    }

    /// The policy call's context: the acting device (`train`: the autodiff one).
    fn cx(&self, train: bool) -> Ctx<'_> {
        Ctx {
            device: if train {
                &self.train_device
            } else {
                &self.device
            },
            obs_dim: self.obs_dim,
            kind: self.kind,
            noise: &self.noise,
        }
    }

    pub fn act_dim(&self) -> usize {
        self.kind.act_dim()
    }

    /// The gridnet's shape in words (`gridnet 8×8: 3 levels 27-32-64-128, no padding`), which
    /// checkpoints record; `None` for the MLP (its shape is the config's `hidden`/`layers`).
    #[cfg_attr(target_arch = "wasm32", allow(irrefutable_let_patterns))]
    pub fn network(&self) -> Option<String> {
        match &self.model {
            #[cfg(not(target_arch = "wasm32"))]
            Net::Grid(g) => Some(g.shape().describe()),
            _ => None,
        }
    }

    /// Trainable parameters of the network.
    pub fn num_params(&self) -> usize {
        each_net!(&self.model, m => burn::module::Module::num_params(m))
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

    /// Whether this agent's network splits its work across rayon's pool: the gridnet on Flex
    /// (its fused convolutions and head). The MLP runs on the calling thread.
    fn uses_pool(&self) -> bool {
        #[cfg(not(target_arch = "wasm32"))]
        if matches!(self.model, Net::Grid(_)) {
            return super::fused::is_flex(&self.device);
        }
        false
    }

    /// `f`, on rayon's pool where [`Agent::uses_pool`] says so (see [`on_pool`]).
    fn pooled<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        if self.uses_pool() { on_pool(f) } else { f() }
    }

    /// [`Agent::pooled`] for a step that changes the agent.
    fn pooled_mut<R: Send>(&mut self, f: impl FnOnce(&mut Agent) -> R + Send) -> R {
        if self.uses_pool() {
            on_pool(|| f(self))
        } else {
            f(self)
        }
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
        rng: &mut (impl Rng + Send),
        deterministic: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(h) = &self.host {
            return h.act(obs, rng, deterministic);
        }
        self.pooled(|| {
            self.valid
                .policy()
                .act(self.cx(false), obs, masks, rng, deterministic)
        })
    }

    /// V(s) for `rows × obs_dim` observations, on the validation model.
    pub fn values(&self, obs: &[f32]) -> Vec<f32> {
        if obs.is_empty() {
            return vec![];
        }
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(h) = &self.host {
            return h.values(obs);
        }
        self.pooled(|| self.valid.policy().values(self.cx(false), obs))
    }

    /// log π(a|s) under the current policy (for `recompute_logprob`); `masks` as in
    /// [`Agent::act`] (`rows × mask_dim`, empty for policies without masks).
    pub fn log_probs(&self, obs: &[f32], actions: &[f32], masks: &[u8]) -> Vec<f32> {
        if obs.is_empty() {
            return vec![];
        }
        self.pooled(|| {
            self.valid
                .policy()
                .log_probs(self.cx(false), obs, actions, masks)
        })
    }

    /// Refreshes the acting copy after the parameters changed.
    pub fn sync(&mut self) {
        self.valid = self.model.valid();
        #[cfg(not(target_arch = "wasm32"))]
        {
            self.host = self.valid.host(self.kind, &self.device);
        }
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
        let m = decode("model weights", || {
            let rec = burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(
                model.to_vec(),
            ))
            .map_err(|e| format!("model weights: {e}"))?;
            self.model.load(rec)
        })?;
        let o = decode("optimizer state", || {
            FusedAdam::init(1e-5)
                .from_bytes(burn::tensor::Bytes::from_bytes_vec(optim.to_vec()))
                .map_err(|e| format!("optimizer state: {e}"))
        })?;
        self.model = m;
        self.optim = o;
        self.sync();
        Ok(())
    }
}

/// burn's record decoders trust their bytes and panic on some malformed ones (found by
/// tests/integration/fuzz.rs: a mutated optimizer record hit "Optimizer record tensors should
/// carry a parameter id"). A checkpoint is untrusted input, so such a panic becomes an error
/// naming the part (natively; the page aborts on a panic and loads no checkpoints).
fn decode<T>(what: &str, f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|_| Err(format!("{what}: malformed (its decoder gave up on it)")))
}

// After the code, like every test item: the house's checks (tests/integration/layers.rs) read a
// file up to its first test attribute.
#[cfg(test)]
impl Agent {
    /// For the trainer's tests: a diverged critic (its output layer's bias set to NaN), the
    /// actor untouched, so that acting still works and only V(s) is non-finite.
    pub(crate) fn diverge_critic_for_test(&mut self) {
        if let Net::Mlp(m) = &mut self.model {
            let out = m.critic.last_mut().expect("a critic has an output layer");
            out.bias = out.bias.take().map(|b| b.map(|t| t.mul_scalar(f32::NAN)));
        }
        self.sync();
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const COEFS: LossCoefs = LossCoefs {
        clip_coef: 0.1,
        clip_vloss: true,
        vf_coef: 0.5,
        ent_coef: 0.01,
    };

    /// An 8×8 gridnet agent on Flex and a minibatch of `n` samples it collected itself
    /// (one-hot observations, a third of the action values valid).
    fn gridnet_batch(n: usize) -> (Agent, TrainBatch) {
        let (h, w) = (8, 8);
        let cells = h * w;
        let kind = ActionKind::Gridnet {
            height: h,
            width: w,
        };
        let agent = Agent::new(cells * 27, kind, 64, 2, false, 7, DeviceKind::Flex).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (obs, masks) = crate::ppo::gridnet::random_inputs(&mut rng, n, cells);
        let (actions, lp) = agent.act(&obs, Some(&masks), &mut rng, false);
        let batch = TrainBatch {
            obs,
            actions,
            // Shifted, so that ratios differ from 1 and some are clipped.
            old_logprob: lp.iter().map(|x| x + rng.random_range(-0.3..0.3)).collect(),
            advantages: (0..n).map(|_| rng.random_range(-2.0..2.0)).collect(),
            returns: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
            old_values: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
            masks,
        };
        (agent, batch)
    }

    /// Every parameter's gradient, flattened, in visiting order.
    fn flat(agent: &Agent, g: &GradientsParams) -> Vec<Vec<f32>> {
        struct Collect<'a>(&'a GradientsParams, Vec<Vec<f32>>);
        impl ModuleVisitor for Collect<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                let g = self
                    .0
                    .get::<D>(p.id)
                    .expect("every parameter has a gradient");
                self.1
                    .push(g.into_data().convert::<f32>().try_to_vec::<f32>().unwrap());
            }
        }
        let mut c = Collect(g, vec![]);
        agent.model.visit(&mut c);
        c.1
    }

    #[test]
    fn a_minibatch_in_pieces_has_the_gradient_of_the_whole() {
        // 300 samples: pieces of 128, 128 and 44 (unequal weights), against one graph over
        // all 300 (itself checked against burn's composed ops in the gridnet's tests).
        let (agent, batch) = gridnet_batch(300);
        let idx: Vec<usize> = (0..300).rev().collect();
        let (whole, sw) = agent
            .minibatch_grads(&batch, &idx, &COEFS, true, usize::MAX)
            .unwrap();
        let (parts, sp) = agent
            .minibatch_grads(&batch, &idx, &COEFS, true, 128)
            .unwrap();
        let (whole, parts) = (flat(&agent, &whole), flat(&agent, &parts));
        assert_eq!(whole.len(), parts.len());
        for (w, p) in whole.iter().zip(&parts) {
            let scale = w.iter().fold(0f32, |m, x| m.max(x.abs()));
            assert!(scale > 0.0, "a parameter without gradient");
            for (a, b) in w.iter().zip(p) {
                assert!(
                    (a - b).abs() <= 1e-4 * scale,
                    "{a} vs {b} (largest {scale})"
                );
            }
        }
        for (a, b) in [
            (sw.policy_loss, sp.policy_loss),
            (sw.value_loss, sp.value_loss),
            (sw.entropy, sp.entropy),
            (sw.approx_kl, sp.approx_kl),
            (sw.clip_fraction, sp.clip_fraction),
        ] {
            assert!((a - b).abs() <= 1e-5 * a.abs().max(1e-2), "{a} vs {b}");
        }
        assert!(sw.clip_fraction > 0.0 && sw.clip_fraction < 1.0);
    }

    #[test]
    fn a_gridnet_step_gives_the_same_bits_on_any_number_of_threads() {
        let (agent, batch) = gridnet_batch(260);
        let idx: Vec<usize> = (0..260).collect();
        let run = |threads: usize| {
            let mut a = Agent {
                model: agent.model.clone(),
                optim: FusedAdam::init(1e-5),
                valid: agent.valid.clone(),
                host: None,
                noise: vec![],
                device: agent.device.clone(),
                train_device: agent.train_device.clone(),
                ..agent
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let s = pool.install(|| a.train_minibatch(&batch, &idx, &COEFS, 1e-3, 0.5, true));
            (s.unwrap(), a.to_bytes().unwrap().0)
        };
        let one = run(1);
        assert!(one.0.grad_norm > 0.0);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }

    /// The lanes' sum against one running f64 sum, over lengths around the lane count.
    #[test]
    fn sum_of_squares_matches_the_running_sum() {
        for n in [0usize, 1, 7, 8, 9, 17, 4_481] {
            let v: Vec<f32> = (0..n)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013)
                .collect();
            let want: f64 = v.iter().map(|&x| (x as f64) * (x as f64)).sum();
            let got = super::sum_of_squares(&v);
            assert!(
                (got - want).abs() <= 1e-12 * want.max(1.0),
                "n = {n}: {got} vs {want}"
            );
        }
    }
}
