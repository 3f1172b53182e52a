//! Sub-commands of the `pgae` binary. Each doc comment below is the `--help` text.

mod bench;
mod eval;
mod gae_cmd;
#[cfg(feature = "report")]
mod report;
mod run_dir;
mod sweep;
mod train;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// pgae: see how truncated rollouts bias PPO's advantage estimates, and train with partial GAE.
#[derive(Debug, Parser)]
#[command(name = "pgae", version, about, long_about = None)]
pub struct Cli {
    /// Without a sub-command: open the notebook app (as `pgae app`).
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Partial GAE over one environment's steps read from CSV: truncated and full-episode
    /// advantages, the bias B_t, and which steps each window trains on.
    Gae(gae_cmd::GaeArgs),
    /// List the environments of this build with their spaces and time limits.
    Envs,
    /// Train PPO with partial GAE; writes metrics.csv, summary.json and checkpoints.
    Train(Box<train::TrainArgs>),
    /// Run a trained policy deterministically and report its returns.
    Eval(eval::EvalArgs),
    /// Train briefly and report steps/s split into env, inference, GAE and update time.
    Bench(Box<bench::BenchArgs>),
    /// A grid of runs from a sweep file, on this machine or a Slurm cluster; resumable.
    Sweep(Box<sweep::SweepArgs>),
    /// Statistics and figures of a sweep folder: results.csv, report.md, plots/*.png|svg.
    #[cfg(feature = "report")]
    Report(report::ReportArgs),
    /// Open the notebook app: live T and ε, advantages vs full GAE, bias by position.
    App,
}

/// An error that maps to a specific exit code (2: bad input).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

pub fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,mujoco=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Gae(args)) => gae_cmd::run(args),
        Some(Command::Envs) => envs(),
        Some(Command::Train(args)) => train::run(*args),
        Some(Command::Eval(args)) => eval::eval(args),
        Some(Command::Bench(args)) => bench::bench(*args),
        Some(Command::Sweep(args)) => sweep::run(*args),
        #[cfg(feature = "report")]
        Some(Command::Report(args)) => report::report(args),
        Some(Command::App) | None => app(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<InputError>().is_some()
                || e.downcast_ref::<pgae::gae::GaeError>().is_some()
            {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

#[cfg(feature = "app")]
fn app() -> anyhow::Result<()> {
    pgae::app::run_native().map_err(anyhow::Error::msg)
}

#[cfg(not(feature = "app"))]
fn app() -> anyhow::Result<()> {
    Err(InputError(
        "this build has no app (built without the `app` feature); see `pgae --help`".into(),
    )
    .into())
}

fn envs() -> anyhow::Result<()> {
    println!(
        "{:<26} {:<32} {:<14} {:>7}  about",
        "id", "observation", "action", "limit"
    );
    for entry in pgae::env::registry() {
        let e = (entry.build)()?;
        let s = e.spec();
        println!(
            "{:<26} {:<32} {:<14} {:>7}  {}{}",
            s.id,
            s.observation_space.to_string(),
            s.action_space.to_string(),
            s.max_episode_steps
                .map(|m| m.to_string())
                .unwrap_or_else(|| "-".into()),
            entry.summary,
            if entry.native_only {
                " [native only]"
            } else {
                ""
            }
        );
    }
    Ok(())
}
