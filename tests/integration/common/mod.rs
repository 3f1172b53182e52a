//! Independent reference computations shared by the tests: the paper's sums written out
//! naively (O(T²), f64), never calling the estimators under test.
#![allow(dead_code, clippy::needless_range_loop)]

pub mod golden;

use pgae::gae::{Bootstrap, GaeParams, Steps};

#[derive(Debug, Clone)]
pub struct Seq {
    pub reward: Vec<f32>,
    pub value: Vec<f32>,
    pub next_value: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
}

impl Seq {
    pub fn steps(&self) -> Steps<'_> {
        Steps {
            reward: &self.reward,
            value: &self.value,
            next_value: &self.next_value,
            terminated: &self.terminated,
            truncated: &self.truncated,
        }
    }
    pub fn len(&self) -> usize {
        self.reward.len()
    }
    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }
}

/// δ_i as the data defines it; `cut` marks the last step of a window (Eq. 12 / 17).
pub fn delta(s: &Seq, i: usize, gamma: f64, cut: Option<Bootstrap>) -> f64 {
    let r = s.reward[i] as f64;
    let v = s.value[i] as f64;
    let nv = s.next_value[i] as f64;
    if s.terminated[i] {
        return r - v; // terminal: V(s_{t+1}) = 0
    }
    if s.truncated[i] {
        return r + gamma * nv - v; // time limit: bootstrap from the final observation
    }
    match cut {
        Some(Bootstrap::Zero) => r - v,
        _ => r + gamma * nv - v,
    }
}

/// Eq. 13: Â_t = Σ_{l=0}^{L} (γλ)^l δ_{t+l}, summing until the episode of t ends or the window
/// `[.., end)` ends. None where a full-episode estimate (`end = None`) is undefined.
pub fn naive_gae(s: &Seq, t: usize, end: Option<usize>, p: &GaeParams) -> Option<f64> {
    let gamma = p.gamma as f64;
    let c = gamma * p.gae_lambda as f64;
    let stop = end.unwrap_or(s.len());
    let mut sum = 0.0;
    for l in 0.. {
        let i = t + l;
        if i >= stop {
            return None; // ran off the data without an episode end (full GAE only)
        }
        let is_cut = end.is_some() && i == stop - 1;
        sum += c.powi(l as i32) * delta(s, i, gamma, is_cut.then_some(p.bootstrap));
        if s.done(i) || is_cut {
            return Some(sum);
        }
    }
    unreachable!()
}

/// Algorithm 1 by explicit simulation: (window start, number of used steps).
pub fn naive_windows(s: &Seq, horizon: usize, partial: usize) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut start = 0;
    while start + horizon <= s.len() {
        let mut last_end: i64 = -1;
        for k in 0..horizon {
            if s.done(start + k) {
                last_end = k as i64;
            }
        }
        let used = if last_end + 1 > partial as i64 {
            (last_end + 1) as usize
        } else {
            partial
        };
        out.push((start, used));
        start += used;
    }
    out
}

pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs()))
}

/// Runs the `pgae` binary with `args` (the CLI tests).
pub fn pgae(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(args)
        .output()
        .expect("run pgae")
}

/// A small fixed-seed generator (splitmix64) for tests whose random choices must reproduce
/// from a printed seed.
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What a spawned child (with `stderr(Stdio::piped())`) wrote to stderr, read to its end.
pub fn stderr_of(child: &mut std::process::Child) -> String {
    use std::io::Read;
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    err
}

/// stdout then stderr of a finished command, as one string.
pub fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
