//! `pgae eval`: the trained policy, deterministic, on fresh environments.

use super::run_dir::RunDir;
use anyhow::{Context, Result};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A run folder written by `pgae train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Episodes to run with the deterministic policy.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the first episode (the next ones use seed+1, ...).
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
}

/// Mean and (population) standard deviation of the returns.
pub fn mean_std(res: &[(f64, usize)]) -> (f64, f64) {
    let n = res.len().max(1) as f64;
    let mean = res.iter().map(|x| x.0).sum::<f64>() / n;
    let std = (res.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    (mean, std)
}

/// What `pgae eval` writes into the run folder (`eval.json`), and `pgae report` reads.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalRecord {
    pub episodes: usize,
    pub seed: u64,
    /// Env steps of the checkpoint evaluated.
    pub global_step: u64,
    pub mean_return: f64,
    pub std_return: f64,
    pub returns: Vec<f64>,
    pub lengths: Vec<usize>,
}

/// Evaluates the run in `dir` and writes its `eval.json`.
pub fn eval_run(dir: &RunDir, episodes: usize, seed: u64) -> Result<EvalRecord> {
    let t = dir.load()?;
    let res = t.evaluate(episodes, seed)?;
    let (mean, std) = mean_std(&res);
    let rec = EvalRecord {
        episodes: res.len(),
        seed,
        global_step: t.global_step(),
        mean_return: mean,
        std_return: std,
        returns: res.iter().map(|x| x.0).collect(),
        lengths: res.iter().map(|x| x.1).collect(),
    };
    pgae::trainer::write_atomic(
        &dir.path.join("eval.json"),
        serde_json::to_string_pretty(&rec)?.as_bytes(),
    )
    .context("writing eval.json")?;
    Ok(rec)
}

pub fn eval(args: EvalArgs) -> Result<()> {
    let dir = RunDir::new(&args.run);
    let rec = eval_run(&dir, args.episodes, args.seed)?;
    for (k, (r, l)) in rec.returns.iter().zip(&rec.lengths).enumerate() {
        println!("episode {k}: return {r:.2}, length {l}");
    }
    println!(
        "{}: mean return {:.2} ± {:.2} over {} episodes (deterministic policy); wrote {}",
        dir.read_summary().map(|s| s.env).unwrap_or_default(),
        rec.mean_return,
        rec.std_return,
        rec.episodes,
        dir.path.join("eval.json").display()
    );
    Ok(())
}
