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
use pgae::ppo::model::ActionKind;
use pgae::ppo::{Agent, DeviceKind, TrainBatch};
use rand::{Rng, SeedableRng};

fn main() {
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
    // One-hot planes as the env gives them (a random valid-looking observation) and masks
    // with about a third of the values valid.
    let mut obs = vec![0f32; mb * cells * 27];
    for cell in obs.chunks_mut(27) {
        for (from, n) in [(0, 5), (5, 5), (10, 3), (13, 8), (21, 6)] {
            cell[from + rng.random_range(0..n)] = 1.0;
        }
    }
    let masks: Vec<u8> = (0..mb * cells * 78)
        .map(|_| rng.random_bool(0.35) as u8)
        .collect();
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
    println!(
        "pgae gridnet {size}x{size} inference {envs} envs: {:.3} ms per batch (median of {}, {} parameters)",
        1e3 * infer[infer.len() / 2],
        infer.len(),
        agent.num_params()
    );
}
