//! `cargo bench --bench envs`: environment steps per second, single-threaded for each env,
//! and vectorized (N = 8, 32) sequentially vs on the thread pool, measured in the same run.
//! With the `mujoco` feature the MuJoCo tasks join, and a second table puts each one's
//! single-thread rate next to bare `mj_step` × frame_skip on the same model (the target is
//! ≥ 0.95×: the port adds only `mj_rnePostConstraint`, the observation and the reward).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pgae::env::{self, Action, Parallelism, Space, VecEnv};
use std::hint::black_box;
use std::time::Instant;

fn action_for(space: &Space, t: usize) -> Vec<f32> {
    match space {
        Space::Discrete(n) => vec![(t % n) as f32],
        Space::MultiDiscrete(nvec) => nvec.iter().map(|n| (t % n) as f32).collect(),
        Space::Box { low, high } => low
            .iter()
            .zip(high)
            .map(|(l, h)| l + (h - l) * (((t * 7919) % 97) as f32 / 97.0))
            .collect(),
    }
}

fn single_steps_per_s(id: &str, steps: usize) -> f64 {
    let mut e = env::make(id).unwrap();
    let space = e.spec().action_space.clone();
    let mut obs = vec![0.0; e.spec().observation_space.flat_dim()];
    e.reset(Some(0), &mut obs).unwrap();
    let acts: Vec<Vec<f32>> = (0..64).map(|t| action_for(&space, t)).collect();
    let t0 = Instant::now();
    for t in 0..steps {
        let a = &acts[t % 64];
        let action = match space {
            Space::Discrete(_) | Space::MultiDiscrete(_) => Action::Discrete(a[0] as usize),
            Space::Box { .. } => Action::Continuous(a),
        };
        if e.step(action, &mut obs).unwrap().done() {
            e.reset(None, &mut obs).unwrap();
        }
    }
    black_box(&obs);
    steps as f64 / t0.elapsed().as_secs_f64()
}

fn vec_steps_per_s(id: &str, n: usize, par: Parallelism, steps: usize) -> f64 {
    let mut v = VecEnv::make(id, n, par).unwrap();
    v.reset(Some(0)).unwrap();
    let space = v.spec().action_space.clone();
    let acts: Vec<f32> = (0..n).flat_map(|t| action_for(&space, t)).collect();
    let iters = steps / n;
    let t0 = Instant::now();
    for _ in 0..iters {
        black_box(v.step(&acts, None).unwrap().reward[0]);
    }
    (iters * n) as f64 / t0.elapsed().as_secs_f64()
}

fn bench(c: &mut Criterion, full: bool) {
    let ids: Vec<&str> = env::registry().iter().map(|e| e.id).collect();
    let mut g = c.benchmark_group("env_step");
    g.throughput(Throughput::Elements(1));
    for id in &ids {
        let mut e = env::make(id).unwrap();
        let space = e.spec().action_space.clone();
        let mut obs = vec![0.0; e.spec().observation_space.flat_dim()];
        e.reset(Some(0), &mut obs).unwrap();
        let a = action_for(&space, 1);
        g.bench_function(*id, |b| {
            b.iter(|| {
                let action = match space {
                    Space::Discrete(_) | Space::MultiDiscrete(_) => Action::Discrete(a[0] as usize),
                    Space::Box { .. } => Action::Continuous(&a),
                };
                if e.step(action, &mut obs).unwrap().done() {
                    e.reset(None, &mut obs).unwrap();
                }
            })
        });
    }
    g.finish();

    println!(
        "\nsteps/s (one thread), and vectorized: sequential vs thread pool ({} cores)",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    println!(
        "{:<26} {:>12} {:>12} {:>12} {:>7} {:>12} {:>12} {:>7}",
        "env", "single", "N=8 seq", "N=8 pool", "ratio", "N=32 seq", "N=32 pool", "ratio"
    );
    for id in &ids {
        let steps = if !full {
            320 // `cargo test --benches`: a smoke test
        } else if env::registry().iter().any(|e| e.id == *id && e.native_only) {
            40_000
        } else {
            200_000
        };
        let s = single_steps_per_s(id, steps);
        let (a8, b8) = (
            vec_steps_per_s(id, 8, Parallelism::Sequential, steps),
            vec_steps_per_s(id, 8, Parallelism::Threads, steps),
        );
        let (a32, b32) = (
            vec_steps_per_s(id, 32, Parallelism::Sequential, steps),
            vec_steps_per_s(id, 32, Parallelism::Threads, steps),
        );
        println!(
            "{id:<26} {s:>12.0} {a8:>12.0} {b8:>12.0} {:>6.2}x {a32:>12.0} {b32:>12.0} {:>6.2}x",
            b8 / a8,
            b32 / a32
        );
    }
}

/// Env steps/s through the port vs bare `mj_step` × frame_skip on the same data, alternating
/// rounds so that both see the same machine state.
#[cfg(feature = "mujoco")]
fn mujoco_vs_raw(full: bool) {
    use pgae::env::mujoco::{Task, step_rates};
    println!("\nMuJoCo: env step vs bare mj_step x frame_skip (one thread, 5 alternating rounds)");
    println!(
        "{:<16} {:>12} {:>12} {:>8}",
        "env", "env steps/s", "raw steps/s", "ratio"
    );
    for task in Task::ALL {
        let (a, b) = step_rates(
            task,
            if full { 4_000 } else { 64 },
            if full { 5 } else { 1 },
        )
        .unwrap();
        println!("{:<16} {a:>12.0} {b:>12.0} {:>7.2}x", task.id(), a / b);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "\nMuJoCo: VecEnv on rayon's pool vs the same threads' bare mj_step x frame_skip running \
         at once (3 alternating rounds under `cargo bench`; the target is >= 0.9x at N = 32 on all {cores} cores)"
    );
    println!(
        "{:<16} {:>4} {:>8} {:>12} {:>12} {:>8}",
        "env", "N", "threads", "pool steps/s", "bare steps/s", "ratio"
    );
    for task in Task::ALL {
        for (n, threads) in [(8usize, 1), (32, 1), (8, cores), (32, cores)] {
            if threads > 1 && cores == 1 || !n.is_multiple_of(threads) {
                continue;
            }
            let (steps, rounds) = if full { (32_000, 3) } else { (320, 1) };
            let (a, b) = pgae::env::mujoco::pool_rates(task, n, threads, steps, rounds).unwrap();
            println!(
                "{:<16} {n:>4} {threads:>8} {a:>12.0} {b:>12.0} {:>7.2}x",
                task.id(),
                a / b
            );
        }
    }
}

#[cfg(not(feature = "mujoco"))]
fn mujoco_vs_raw(_full: bool) {}

fn bench_all(c: &mut Criterion) {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing: run briefly then.
    let full = std::env::args().any(|a| a == "--bench");
    bench(c, full);
    mujoco_vs_raw(full);
}

criterion_group!(benches, bench_all);
criterion_main!(benches);
