//! `pgae eval`: the trained policy, deterministic, on fresh environments.

use super::run_dir::RunDir;
use anyhow::Result;
use clap::Args;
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

pub fn eval(args: EvalArgs) -> Result<()> {
    let t = RunDir::new(&args.run).load()?;
    let res = t.evaluate(args.episodes, args.seed)?;
    for (k, (r, l)) in res.iter().enumerate() {
        println!("episode {k}: return {r:.2}, length {l}");
    }
    let (mean, std) = mean_std(&res);
    println!(
        "{}: mean return {mean:.2} ± {std:.2} over {} episodes (deterministic policy)",
        t.run_config().env_id,
        res.len()
    );
    Ok(())
}
