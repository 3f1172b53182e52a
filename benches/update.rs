//! temp profile
use pgae::ppo::loss::LossCoefs;
use pgae::ppo::model::ActionKind;
use pgae::ppo::{Agent, DeviceKind, TrainBatch};
use std::time::Instant;
use burn::prelude::*;

fn main() {
    let (d, a, n) = (11usize, 3usize, 2048usize);
    let mut s = 1u64;
    let mut r = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((s >> 40) as f32) / (1u64 << 24) as f32 - 0.5 };
    let batch = TrainBatch {
        obs: (0..n * d).map(|_| r()).collect(),
        actions: (0..n * a).map(|_| r()).collect(),
        old_logprob: (0..n).map(|_| r() - 3.0).collect(),
        advantages: (0..n).map(|_| r()).collect(),
        returns: (0..n).map(|_| r()).collect(),
        old_values: (0..n).map(|_| r()).collect(),
        masks: vec![],
    };
    let mut agent = Agent::new(d, ActionKind::Continuous(a), 64, 2, false, 1, DeviceKind::Flex).unwrap();
    let coefs = LossCoefs { clip_coef: 0.2, clip_vloss: true, vf_coef: 0.5, ent_coef: 0.0 };
    let idx: Vec<usize> = (0..n).collect();
    for _ in 0..200 { agent.train_minibatch(&batch, &idx[..64], &coefs, 3e-4, 0.5, true); }
    let k = 2000;
    let t = Instant::now();
    for i in 0..k { let o = (i * 64) % (n - 64); agent.train_minibatch(&batch, &idx[o..o + 64], &coefs, 3e-4, 0.5, true); }
    println!("train_minibatch: {:.1} us", t.elapsed().as_secs_f64() / k as f64 * 1e6);
    let dev = Device::flex().autodiff();
    let x: Tensor<1> = Tensor::ones([64], &dev).require_grad();
    let y: Tensor<1> = Tensor::ones([64], &dev);
    let t = Instant::now();
    let mut z = x.clone();
    for _ in 0..10000 { z = z + y.clone(); }
    println!("autodiff add [64]: {:.2} us", t.elapsed().as_secs_f64() / 1e4 * 1e6);
    drop(z);
    let dv = Device::flex();
    let x: Tensor<1> = Tensor::ones([64], &dv);
    let t = Instant::now();
    let mut z = x.clone();
    for _ in 0..10000 { z = z + x.clone(); }
    println!("plain add [64]: {:.2} us", t.elapsed().as_secs_f64() / 1e4 * 1e6);
    let w: Tensor<2> = Tensor::ones([64, 64], &dv);
    let h: Tensor<2> = Tensor::ones([64, 64], &dv);
    let t = Instant::now();
    for _ in 0..10000 { let _ = h.clone().matmul(w.clone()); }
    let mut v: Vec<f32> = (0..16384).map(|i| (i as f32 - 8192.0) / 2000.0).collect();
    let t = Instant::now();
    for _ in 0..10000 { pgae::ppo::dense::tanh_in_place(std::hint::black_box(&mut v)); }
    println!("tanh_in_place 16384: {:.2} us", t.elapsed().as_secs_f64() / 1e4 * 1e6);
    println!("plain matmul 64x64x64: {:.2} us", t.elapsed().as_secs_f64() / 1e4 * 1e6);
}
#[allow(dead_code)]
fn tanh_bench() {}
