//! One PPO minibatch update of the gridnet policy (forward, masked log-probs and entropy,
//! clipped loss, backward, gradient clipping, Adam), timed: what bounds microRTS training on
//! a CPU. `scripts/bench-gridnet.sh` runs it beside the same update in PyTorch
//! (`benches/peers/gridnet_torch.py`, gym-microrts' network) and prints the ratio.
//!
//! `cargo run --release --example gridnet_update -- [SIZE] [MINIBATCH] [REPS] [DEVICE] [ENVS]`
//! prints `pgae gridnet SIZE×SIZE minibatch M: X ms per sample (median of REPS)`, then the
//! inference that picks actions during collection (forward pass, masks applied, one action
//! per cell sampled, for ENVS observations, default 8): `... inference ENVS envs: Y ms per
//! batch`; DEVICE as `pgae train --device` (flex, or ndarray in a build with that feature).

use pgae::ppo::fused::loss::LossCoefs;
use pgae::ppo::gridnet::GridnetShape;
use pgae::ppo::model::ActionKind;
use pgae::ppo::{Agent, DeviceKind, TrainBatch};
use rand::{Rng, SeedableRng};

/// Multiply-add FLOPs (2 per multiply-add) of one forward pass of the gridnet for one
/// observation, counted from its layers: each 3×3 conv at its input's resolution, each
/// transposed conv over its input's pixels, the critic's two dense layers.
fn forward_flops(size: usize) -> f64 {
    let shape = GridnetShape::for_map(size, size);
    let [h, w] = shape.padded;
    let chans = shape.encoder_channels();
    let mut flops = 0.0;
    for l in 0..shape.levels {
        let px = (h >> l) * (w >> l);
        flops += 2.0 * (px * chans[l] * chans[l + 1] * 9) as f64;
    }
    let dchans = shape.decoder_channels();
    for l in 0..shape.levels {
        let px = (h >> (shape.levels - l)) * (w >> (shape.levels - l));
        flops += 2.0 * (px * dchans[l] * dchans[l + 1] * 9) as f64;
    }
    flops + 2.0 * (shape.bottleneck_len() * 128 + 128) as f64
}

/// One core's f32 FMA throughput, measured: 12 independent chains of 8-wide FMAs (AVX2),
/// GFLOP/s; `None` without FMA.
fn fma_peak_gflops() -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return None;
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn run(iters: usize) -> f32 {
            use std::arch::x86_64::*;
            let a = _mm256_set1_ps(0.999_999);
            let b = _mm256_set1_ps(1e-7);
            let mut acc = [_mm256_set1_ps(1.0); 12];
            for _ in 0..iters {
                for x in acc.iter_mut() {
                    *x = _mm256_fmadd_ps(*x, a, b);
                }
            }
            let mut out = [0f32; 8];
            let mut s = _mm256_setzero_ps();
            for x in acc {
                s = _mm256_add_ps(s, x);
            }
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
            out.iter().sum()
        }
        let iters = 20_000_000;
        let mut best = 0.0f64;
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            std::hint::black_box(unsafe { run(iters) });
            let s = t0.elapsed().as_secs_f64();
            best = best.max((iters * 12 * 8 * 2) as f64 / s / 1e9);
        }
        Some(best)
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

fn main() {
    pgae::ppo::fused::keep_freed_memory();
    let arg = |i: usize, d: usize| {
        std::env::args()
            .nth(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (size, mb, reps) = (arg(1, 16), arg(2, 256), arg(3, 5));
    let device = std::env::args()
        .nth(4)
        .map(|d| {
            <DeviceKind as clap::ValueEnum>::from_str(&d, true)
                .expect("a device as `pgae train --device` names it")
        })
        .unwrap_or(DeviceKind::Flex);
    let kind = ActionKind::Gridnet {
        height: size,
        width: size,
    };
    let cells = size * size;
    let mut agent = Agent::new(cells * 27, kind, 64, 2, false, 1, device).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (obs, masks) = pgae::ppo::gridnet::random_inputs(&mut rng, mb, cells);
    let (actions, old_logprob) = agent.act(&obs, Some(&masks), &mut rng, false);
    let envs = arg(5, 8).min(mb);
    let (env_obs, env_masks) = (&obs[..envs * cells * 27], &masks[..envs * cells * 78]);
    agent.act(env_obs, Some(env_masks), &mut rng, false); // warm-up
    let mut infer: Vec<f64> = (0..reps.max(5) * 4)
        .map(|_| {
            let t0 = std::time::Instant::now();
            std::hint::black_box(agent.act(env_obs, Some(env_masks), &mut rng, false));
            t0.elapsed().as_secs_f64()
        })
        .collect();
    infer.sort_by(f64::total_cmp);
    let batch = TrainBatch {
        obs,
        actions,
        old_logprob,
        advantages: (0..mb).map(|_| rng.random_range(-1.0..1.0)).collect(),
        returns: (0..mb).map(|_| rng.random_range(-1.0..1.0)).collect(),
        old_values: vec![0.0; mb],
        masks,
    };
    let idx: Vec<usize> = (0..mb).collect();
    let coefs = LossCoefs {
        clip_coef: 0.1,
        clip_vloss: true,
        vf_coef: 0.5,
        ent_coef: 0.01,
    };
    agent.train_minibatch(&batch, &idx, &coefs, 2.5e-4, 0.5, true); // warm-up
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = std::time::Instant::now();
            agent
                .train_minibatch(&batch, &idx, &coefs, 2.5e-4, 0.5, true)
                .expect("a finite update");
            t0.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let med = times[times.len() / 2];
    println!(
        "pgae gridnet {size}x{size} minibatch {mb}: {:.3} ms per sample (median of {reps}, {device:?})",
        1e3 * med / mb as f64
    );
    // The update's work by the usual count (backward ≈ 2 × forward): an estimate from the
    // layers, not a hardware counter.
    let flops = 3.0 * forward_flops(size) * mb as f64;
    let achieved = flops / med / 1e9;
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse::<usize>().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    match fma_peak_gflops() {
        Some(peak) => println!(
            "pgae gridnet {size}x{size} update: {achieved:.1} GFLOP/s by a count of {:.2} MFLOP per sample \
             (3 × forward); one core's measured f32 FMA peak {peak:.0} GFLOP/s, × {threads} threads = \
             {:.0}: {:.0} % of it",
            3.0 * forward_flops(size) / 1e6,
            peak * threads as f64,
            100.0 * achieved / (peak * threads as f64)
        ),
        None => println!(
            "pgae gridnet {size}x{size} update: {achieved:.1} GFLOP/s (no FMA peak measured)"
        ),
    }
    println!(
        "pgae gridnet {size}x{size} inference {envs} envs: {:.3} ms per batch (median of {}, {} parameters)",
        1e3 * infer[infer.len() / 2],
        infer.len(),
        agent.num_params()
    );
}
