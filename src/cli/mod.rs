//! Sub-commands of the `pgae` binary. Each doc comment below is the `--help` text.

/// `outln!` for the command line's own output. A closed stdout (`pgae sweep --dry-run | head`)
/// ends the printing, not the command: a sweep or a training run piped into `head` goes on and
/// finishes its runs instead of panicking at its next line.
macro_rules! outln {
    () => { $crate::cli::write_stdout(format_args!("")) };
    ($($arg:tt)*) => { $crate::cli::write_stdout(format_args!($($arg)*)) };
}

mod bench;
mod eval;
mod gae_cmd;
mod lock;
#[cfg(feature = "report")]
mod report;
mod run_dir;
mod sweep;
mod train;

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a write to stdout failed: later lines are dropped without another attempt.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// One line to stdout (see [`outln!`]). A broken pipe drops this and every later line quietly;
/// any other error (a full disk under `> file`) is reported once on stderr.
pub(crate) fn write_stdout(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    let written = out
        .write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush());
    if let Err(e) = written {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("warning: writing to stdout failed ({e}); the rest of the output is dropped");
        }
    }
}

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
    /// Print the named presets (`--preset`) as their TOML files, comments and all; with a
    /// name, that one only.
    Presets {
        /// paper, cleanrl, authors or microrts (default: all).
        name: Option<pgae::ppo::Preset>,
    },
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
    App(AppArgs),
}

#[derive(Debug, clap::Args, Default)]
pub struct AppArgs {
    /// Start with these settings, written as the page's URL hash, e.g.
    /// `env=MicroRTS-basesWorkers8x8-vs-WorkerRush&horizon=128&partial=64` (default: the
    /// settings of the last session).
    #[arg(long)]
    pub settings: Option<String>,
    /// Open this sweep folder in the Experiments cell (`pgae sweep FILE --out DIR`).
    #[arg(long, value_name = "DIR")]
    pub sweep: Option<std::path::PathBuf>,
}

/// An error that maps to a specific exit code (2: bad input).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

pub fn main() -> ExitCode {
    pgae::ppo::fused::keep_freed_memory();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,mujoco=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse_from(expand_auto_tau(std::env::args_os()));
    let result = match cli.command {
        Some(Command::Gae(args)) => gae_cmd::run(args),
        Some(Command::Envs) => envs(),
        Some(Command::Presets { name }) => presets(name),
        Some(Command::Train(args)) => train::run(*args),
        Some(Command::Eval(args)) => eval::eval(args),
        Some(Command::Bench(args)) => bench::bench(*args),
        Some(Command::Sweep(args)) => sweep::run(*args),
        #[cfg(feature = "report")]
        Some(Command::Report(args)) => report::report(args),
        Some(Command::App(args)) => app(args),
        None => app(AppArgs::default()),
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
fn app(args: AppArgs) -> anyhow::Result<()> {
    if let Some(d) = &args.sweep {
        // Refused here, with the reason, rather than as a red line inside the window.
        pgae::experiments::load_grid(d).map_err(InputError)?;
    }
    pgae::app::run_native(args.settings.as_deref(), args.sweep.as_deref())
        .map_err(anyhow::Error::msg)
}

#[cfg(not(feature = "app"))]
fn app(_args: AppArgs) -> anyhow::Result<()> {
    Err(InputError(
        "this build has no app (built without the `app` feature); see `pgae --help`".into(),
    )
    .into())
}

fn presets(name: Option<pgae::ppo::Preset>) -> anyhow::Result<()> {
    for p in pgae::ppo::Preset::ALL {
        if name.is_none_or(|n| n == p) {
            outln!("# --preset {p} (configs/presets/{p}.toml)\n{}", p.toml());
        }
    }
    Ok(())
}

fn envs() -> anyhow::Result<()> {
    outln!(
        "{:<26} {:<32} {:<14} {:>7}  about",
        "id",
        "observation",
        "action",
        "limit"
    );
    for entry in pgae::env::registry() {
        let e = (entry.build)()?;
        let s = e.spec();
        outln!(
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
    #[cfg(feature = "microrts")]
    outln!(
        "{:<26} {:<32} {:<14} {:>7}  microRTS (Java engine of gym-microrts 0.6.0; gridnet policy, --preset microrts, --env-arg opponents|max_steps|reward_weights) [native only]\n{:<26} bots: {}; SelfPlay (MicroRTS-<map>-vs-SelfPlay: the policy plays both players, two envs per game)",
        "MicroRTS-<map>-vs-<Bot>",
        "Box(0, 1, H·W·27)",
        "MultiDiscrete",
        pgae::env::microrts::DEFAULT_MAX_STEPS,
        "",
        pgae::env::microrts::Bot::ALL.map(|b| b.name()).join(", ")
    );
    #[cfg(not(feature = "microrts"))]
    outln!("(microRTS ids MicroRTS-<map>-vs-<Bot> need the `microrts` feature)");
    Ok(())
}

/// `--partial auto:τ` is `--partial auto --auto-tau τ` (the short form the README and the app
/// use); every other argument passes through unchanged.
fn expand_auto_tau(args: impl IntoIterator<Item = std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    use pgae::gae::PartialRule;
    let mut out = Vec::new();
    let mut args = args.into_iter().peekable();
    while let Some(a) = args.next() {
        // The short form is recognised by the rule's own parser (PartialRule::auto_tau_of).
        let (tau, separate) = match a.to_str() {
            Some("--partial") => match args.peek().and_then(|v| v.to_str()) {
                Some(v) => (PartialRule::auto_tau_of(v).map(str::to_string), true),
                None => (None, false),
            },
            Some(s) => match s.strip_prefix("--partial=") {
                Some(v) => (PartialRule::auto_tau_of(v).map(str::to_string), false),
                None => (None, false),
            },
            None => (None, false),
        };
        match tau {
            Some(tau) => {
                if separate {
                    args.next();
                }
                out.extend([
                    "--partial".into(),
                    "auto".into(),
                    "--auto-tau".into(),
                    tau.into(),
                ]);
            }
            None => out.push(a),
        }
    }
    out
}

#[cfg(test)]
mod auto_tau_tests {
    use super::expand_auto_tau;

    fn expand(a: &[&str]) -> Vec<String> {
        expand_auto_tau(a.iter().map(|s| s.into()))
            .into_iter()
            .map(|s| s.into_string().unwrap())
            .collect()
    }

    #[test]
    fn auto_with_tau_expands_and_nothing_else_changes() {
        assert_eq!(
            expand(&["pgae", "train", "--partial", "auto:0.05", "--seed", "3"]),
            [
                "pgae",
                "train",
                "--partial",
                "auto",
                "--auto-tau",
                "0.05",
                "--seed",
                "3"
            ]
        );
        assert_eq!(
            expand(&["pgae", "train", "--partial=AUTO:0.2"]),
            ["pgae", "train", "--partial", "auto", "--auto-tau", "0.2"]
        );
        for same in [
            &["pgae", "train", "--partial", "auto"][..],
            &["pgae", "train", "--partial", "64"],
            &["pgae", "train", "--partial=32"],
            &["pgae", "train", "--env", "auto:1"],
        ] {
            assert_eq!(expand(same), same);
        }
    }
}
