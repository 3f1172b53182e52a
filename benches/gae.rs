//! `cargo bench --bench gae`: the batched truncated-GAE kernel at the trainer's layout
//! (time-major T × N), in ns per element, next to a straightforward per-env scalar loop
//! (env by env, step by step, as most Python ports write it) measured in the same process.
#![allow(clippy::needless_range_loop)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pgae::gae::{self, Bootstrap, GaeParams, Steps};
use std::hint::black_box;
use std::time::Instant;

struct Data {
    reward: Vec<f32>,
    value: Vec<f32>,
    next_value: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

fn data(len: usize) -> Data {
    // A small LCG: deterministic, no dependence on rand's algorithms.
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32
    };
    let mut d = Data {
        reward: vec![0.0; len],
        value: vec![0.0; len],
        next_value: vec![0.0; len],
        terminated: vec![false; len],
        truncated: vec![false; len],
    };
    for i in 0..len {
        d.reward[i] = next();
        d.value[i] = next();
        d.next_value[i] = next();
        d.terminated[i] = next() < 0.005;
        d.truncated[i] = next() < 0.002;
    }
    d
}

fn steps(d: &Data) -> Steps<'_> {
    Steps {
        reward: &d.reward,
        value: &d.value,
        next_value: &d.next_value,
        terminated: &d.terminated,
        truncated: &d.truncated,
    }
}

/// Baseline: env-major scalar loop with a carried `last_gae`, as in CleanRL's numpy loop.
fn scalar_baseline(p: &GaeParams, n: usize, rows: usize, d: &Data, out: &mut [f32]) {
    for e in 0..n {
        let mut last = 0.0f32;
        for t in (0..rows).rev() {
            let i = t * n + e;
            let nt = if d.terminated[i] { 0.0 } else { 1.0 };
            let nd = if d.terminated[i] || d.truncated[i] {
                0.0
            } else {
                1.0
            };
            let cont = if t == rows - 1 { 0.0 } else { nd };
            let delta = d.reward[i] + p.gamma * nt * d.next_value[i] - d.value[i];
            last = delta + p.gamma * p.gae_lambda * cont * last;
            out[i] = last;
        }
    }
}

const SHAPES: [(usize, usize); 3] = [(2048, 1), (128, 32), (1024, 64)];

fn bench(c: &mut Criterion) {
    let p = GaeParams {
        gamma: 0.99,
        gae_lambda: 0.95,
        bootstrap: Bootstrap::Value,
    };
    let mut g = c.benchmark_group("truncated_gae");
    for (rows, n) in SHAPES {
        let d = data(rows * n);
        let mut out = vec![0.0; rows * n];
        g.throughput(Throughput::Elements((rows * n) as u64));
        g.bench_with_input(
            BenchmarkId::new("kernel", format!("T{rows}xN{n}")),
            &(),
            |b, _| {
                b.iter(|| {
                    gae::truncated_gae_batch_into(&p, n, &steps(&d), black_box(&mut out)).unwrap()
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("scalar_baseline", format!("T{rows}xN{n}")),
            &(),
            |b, _| b.iter(|| scalar_baseline(&p, n, rows, &d, black_box(&mut out))),
        );
    }
    g.finish();

    // The summary in the unit the issue asks for, measured here and now.
    println!("\nns per element (best of 20 runs of 50 calls, one thread):");
    println!(
        "{:>12} {:>10} {:>10} {:>8}",
        "T x N", "kernel", "baseline", "ratio"
    );
    for (rows, n) in SHAPES {
        let d = data(rows * n);
        let mut out = vec![0.0; rows * n];
        let best = |f: &mut dyn FnMut()| {
            (0..20)
                .map(|_| {
                    let t0 = Instant::now();
                    for _ in 0..50 {
                        f();
                    }
                    t0.elapsed().as_secs_f64() * 1e9 / (50 * rows * n) as f64
                })
                .fold(f64::INFINITY, f64::min)
        };
        let k = best(&mut || {
            gae::truncated_gae_batch_into(&p, n, &steps(&d), black_box(&mut out)).unwrap()
        });
        let s = best(&mut || scalar_baseline(&p, n, rows, &d, black_box(&mut out)));
        println!(
            "{:>12} {:>10.3} {:>10.3} {:>7.1}x",
            format!("{rows}x{n}"),
            k,
            s,
            s / k
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
