//! `cargo bench --features microrts --bench microrts`: microRTS env steps/s through pgae,
//! against the engine's own share, on one map and opponent (env vars `MAP`, `BOT`, `N`,
//! `STEPS`; default basesWorkers16x16 vs CoacAI, 24 envs, 300 steps of all envs).
//!
//! Rows: `step` (pgae's [`MicroRtsVecEnv::step`]: the engine, the JNI calls, and decoding
//! observation and mask into gym-microrts' encoding), `engine` (the same JNI calls without the
//! decoding), each with no-op actions and with uniformly random valid actions (sampled in
//! Rust, not timed); the JNI floor (a trivial static call) times the calls per step gives the
//! JNI share. `scripts/bench-microrts.sh` runs this beside gym-microrts' Python env.
//! Under `cargo test` (no `--bench` argument) it runs 20 steps as a smoke test.

use pgae::env::microrts::{
    Bot, MicroRtsConfig, MicroRtsVecEnv, jni_call_seconds, sample_valid_actions,
};
use rand::SeedableRng;
use std::time::Instant;

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let var = |k: &str, d: &str| std::env::var(k).unwrap_or_else(|_| d.to_string());
    let map = var("MAP", "basesWorkers16x16");
    let bot: Bot = var("BOT", "CoacAI")
        .parse()
        .unwrap_or_else(|e| panic!("{e}"));
    let n: usize = var("N", "24").parse().expect("N: a whole number");
    let steps: usize = if bench {
        var("STEPS", "300").parse().expect("STEPS: a whole number")
    } else {
        20
    };
    let mut env = MicroRtsVecEnv::new(MicroRtsConfig::new(&map, vec![bot; n]))
        .unwrap_or_else(|e| panic!("{e}"));
    let cells = env.height() * env.width();
    let noop = vec![0i32; n * cells * 7];
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    // Warm-up (the JVM compiles the engine's hot paths in the first few hundred steps).
    env.reset().unwrap();
    for _ in 0..steps.min(200) {
        env.step(&noop).unwrap();
    }
    let mut rows = Vec::new();
    for random in [false, true] {
        for engine_only in [false, true] {
            env.reset().unwrap();
            let mut acts = noop.clone();
            let mut timed = 0.0;
            for _ in 0..steps {
                if random {
                    sample_valid_actions(env.mask(), env.source(), &mut rng, &mut acts);
                }
                let t0 = Instant::now();
                if engine_only {
                    env.step_engine(&acts).unwrap();
                    timed += t0.elapsed().as_secs_f64();
                    // The source cells for sampling are decoded outside the timing.
                    if random {
                        env.refresh();
                    }
                } else {
                    env.step(&acts).unwrap();
                    timed += t0.elapsed().as_secs_f64();
                }
            }
            rows.push((random, engine_only, (steps * n) as f64 / timed));
        }
    }
    let t0 = Instant::now();
    for _ in 0..steps {
        env.refresh();
    }
    let decode_s = t0.elapsed().as_secs_f64() / steps as f64;
    let jni = jni_call_seconds(if bench { 100_000 } else { 100 }).unwrap();
    // gameStep + getMasks, the two fields, and per env two get_element + two region copies.
    let calls = 4 + 4 * n;
    println!(
        "microRTS {} vs {bot}, {n} envs, {steps} steps ({} cores)",
        env.map_path(),
        std::thread::available_parallelism()
            .map(|c| c.get())
            .unwrap_or(1)
    );
    println!(
        "{:<8} {:<10} {:>14} {:>12}",
        "actions", "path", "env steps/s", "ms / step"
    );
    for (random, engine_only, sps) in &rows {
        println!(
            "{:<8} {:<10} {:>14.0} {:>12.3}",
            if *random { "random" } else { "no-op" },
            if *engine_only { "engine" } else { "step" },
            sps,
            1e3 * n as f64 / sps
        );
    }
    let step_s = n as f64 / rows[2].2; // random actions, full step
    let engine_s = n as f64 / rows[3].2;
    println!(
        "JNI floor {:.2} µs/call × {calls} calls/step = {:.3} ms ({:.1} % of a step); decoding {:.1} % of a step",
        jni * 1e6,
        jni * calls as f64 * 1e3,
        100.0 * jni * calls as f64 / step_s,
        100.0 * (step_s - engine_s).max(0.0) / step_s
    );
    println!(
        "decoding alone: {:.3} ms per step of {n} envs",
        decode_s * 1e3
    );
    println!("pgae_microrts_sps_random {:.1}", rows[2].2);
    println!("pgae_microrts_sps_noop {:.1}", rows[0].2);
}
