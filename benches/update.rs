//! `cargo bench --bench update`: one PPO minibatch step of the MLP actor-critic (the
//! `--preset cleanrl` shape: Hopper's 11 observations, 3 actions, two 64-unit tanh layers,
//! minibatches of 64, value clipping, gradient clipping at 0.5), as pgae trains it (the fused
//! operations of `ppo::fused::dense`, `ppo::fused::gaussian`, `ppo::fused::loss` and `ppo::fused::adam`) beside the same
//! step from burn's own composed operations and `Adam` (pgae's update before them), in the
//! same process on the same data. Prints µs per minibatch and the ratio; also the tanh kernel
//! against libm's `tanhf`.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use pgae::ppo::fused::dense::tanh_in_place;
use pgae::ppo::fused::loss::{LossCoefs, ppo_loss_composed};
use pgae::ppo::model::{ActionKind, ActorCritic, gaussian_log_prob_entropy_composed, mlp_composed};
use pgae::ppo::{Agent, DeviceKind, TrainBatch};
use std::hint::black_box;
use std::time::Instant;

const OBS: usize = 11;
const ACT: usize = 3;
const SAMPLES: usize = 2048;
const MB: usize = 64;

fn batch() -> TrainBatch {
    let mut s = 0x9E37_79B9u64;
    let mut r = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32 - 0.5
    };
    let mut col = |n: usize, shift: f32| (0..n).map(|_| r() + shift).collect::<Vec<f32>>();
    TrainBatch {
        obs: col(SAMPLES * OBS, 0.0),
        actions: col(SAMPLES * ACT, 0.0),
        old_logprob: col(SAMPLES, -2.8),
        advantages: col(SAMPLES, 0.0),
        returns: col(SAMPLES, 0.0),
        old_values: col(SAMPLES, 0.0),
        masks: vec![],
    }
}

const COEFS: LossCoefs = LossCoefs {
    clip_coef: 0.2,
    clip_vloss: true,
    vf_coef: 0.5,
    ent_coef: 0.0,
};

/// The composed step, as `Agent::train_minibatch` did it before the fused operations.
struct Composed {
    model: ActorCritic,
    optim: burn::optim::ModuleOptimizer,
    device: Device,
}

impl Composed {
    fn step(&mut self, b: &TrainBatch, idx: &[usize]) {
        let d = &self.device;
        let g = |src: &[f32], w: usize| {
            let mut v = Vec::with_capacity(idx.len() * w);
            for &i in idx {
                v.extend_from_slice(&src[i * w..(i + 1) * w]);
            }
            v
        };
        let t2 = |v: Vec<f32>, w: usize| {
            Tensor::<2>::from_data(TensorData::new(v.clone(), [v.len() / w, w]), d)
        };
        let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v.clone(), [v.len()]), d);
        let mut adv = g(&b.advantages, 1);
        let n = adv.len() as f32;
        let mean = adv.iter().sum::<f32>() / n;
        let std = (adv.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / (n - 1.0)).sqrt();
        adv.iter_mut().for_each(|x| *x = (*x - mean) / (std + 1e-8));
        let obs = t2(g(&b.obs, OBS), OBS);
        let m = &self.model;
        let mean = mlp_composed(&m.actor, obs.clone(), false);
        let log_std = m.log_std.as_ref().unwrap().val();
        let (lp, ent) =
            gaussian_log_prob_entropy_composed(mean, log_std, t2(g(&b.actions, ACT), ACT));
        let v = mlp_composed(&m.critic, obs, false).squeeze_dim::<1>(1);
        let out = ppo_loss_composed(
            lp,
            ent,
            v,
            t1(g(&b.old_logprob, 1)),
            t1(adv),
            t1(g(&b.returns, 1)),
            t1(g(&b.old_values, 1)),
            &COEFS,
        );
        let mut grads = GradientsParams::from_grads(out.loss.backward(), &self.model);
        // Global-norm clipping at 0.5, as the agent does it.
        struct Sq<'a>(&'a GradientsParams, Option<Tensor<1>>);
        impl ModuleVisitor for Sq<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                if let Some(g) = self.0.get::<D>(p.id) {
                    let s = g.powi_scalar(2).sum();
                    self.1 = Some(match self.1.take() {
                        Some(a) => a + s,
                        None => s,
                    });
                }
            }
        }
        let mut sq = Sq(&grads, None);
        self.model.visit(&mut sq);
        let norm = sq.1.unwrap().into_scalar::<f32>().sqrt();
        if norm > 0.5 {
            struct Scale<'a>(&'a mut GradientsParams, f32);
            impl ModuleVisitor for Scale<'_> {
                fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                    if let Some(g) = self.0.remove::<D>(p.id) {
                        self.0.register(p.id, g.mul_scalar(self.1));
                    }
                }
            }
            self.model
                .visit(&mut Scale(&mut grads, 0.5 / (norm + 1e-6)));
        }
        self.model = self.optim.step(3e-4, self.model.clone(), grads);
    }
}

/// µs per call of `f` over `rounds` calls, after `rounds / 10` warm-up calls.
fn time(rounds: usize, mut f: impl FnMut(usize)) -> f64 {
    for i in 0..rounds / 10 {
        f(i);
    }
    let t = Instant::now();
    for i in 0..rounds {
        f(i);
    }
    t.elapsed().as_secs_f64() / rounds as f64 * 1e6
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing: run briefly then.
    let full = std::env::args().any(|a| a == "--bench");
    let rounds = if full { 3000 } else { 30 };
    let b = batch();
    let idx: Vec<usize> = (0..SAMPLES).map(|i| (i * 7919) % SAMPLES).collect();
    let slice = |i: usize| {
        let o = (i * MB) % (SAMPLES - MB);
        &idx[o..o + MB]
    };
    let kind = ActionKind::Continuous(ACT);
    let mut agent = Agent::new(OBS, kind, 64, 2, false, 1, DeviceKind::Flex).unwrap();
    let device = Device::flex().autodiff();
    let mut composed = Composed {
        model: ActorCritic::new(OBS, kind, 64, 2, false, 1, &device),
        optim: AdamConfig::new().with_epsilon(1e-5).init(),
        device,
    };
    // Alternate the two, twice, so drift on a shared machine hits both.
    let (mut f, mut c) = (vec![], vec![]);
    for _ in 0..2 {
        f.push(time(rounds, |i| {
            black_box(agent.train_minibatch(&b, slice(i), &COEFS, 3e-4, 0.5, true));
        }));
        c.push(time(rounds, |i| composed.step(&b, slice(i))));
    }
    let best = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let (f, c) = (best(&f), best(&c));
    println!(
        "update, minibatch of {MB} (obs {OBS}, act {ACT}, 64-64 tanh): fused {f:.1} µs, burn composed {c:.1} µs: {:.2}x",
        c / f
    );
    let mut v: Vec<f32> = (0..16384).map(|i| (i as f32 - 8192.0) / 2000.0).collect();
    let ours = time(rounds, |_| tanh_in_place(black_box(&mut v)));
    let libm = time(rounds, |_| {
        for x in black_box(&mut v).iter_mut() {
            *x = x.tanh();
        }
    });
    println!(
        "tanh of 16384 values: pgae {ours:.1} µs, libm {libm:.1} µs: {:.2}x",
        libm / ours
    );
}
