//! `pgae train`: a run folder, the sinks its events go to, and the loop that drives the
//! trainer (checkpoints every k iterations, at the end and on Ctrl-C).

use super::lock::FolderLock;
use super::run_dir::{self, RunDir};
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pgae::events::{Event, EventSink, FanOut};
use pgae::ppo::{DeviceKind, PpoConfig, PpoOverrides, Preset};
use pgae::trainer::{RunConfig, Status, Trainer};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Environment id (`pgae envs` lists them).
    #[arg(long, default_value = "CartPole-v1")]
    pub env: String,
    /// An environment argument KEY=VALUE (repeatable), as `gymnasium.make(id, KEY=VALUE)`:
    /// microRTS takes `opponents=CoacAI:18,RandomBiasedAI:2,LightRush:2,WorkerRush:2` (env i
    /// plays the (i mod length)-th), `max_steps=2000`, `reward_weights=10,1,1,0.2,1,4`.
    #[arg(long = "env-arg", value_name = "KEY=VALUE", value_parser = pgae::env::parse_env_arg)]
    pub env_arg: Vec<(String, String)>,
    /// Start from a named hyperparameter set instead of the environment's tuned defaults
    /// (configs/<env>.toml).
    #[arg(long)]
    pub preset: Option<Preset>,
    /// A TOML file of hyperparameters, applied over the preset or the env defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: config.toml, metrics.csv, summary.json, checkpoint.pgae
    /// (default: runs/<env>-<seed>-<unix time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint. With --total-steps N the
    /// run's budget becomes N steps in all (not N more); other hyperparameter flags are
    /// refused (the run keeps its own).
    #[arg(long, conflicts_with_all = ["preset", "config", "out", "env_arg"])]
    pub resume: Option<PathBuf>,
    /// Start the new run from the trained policy of another run (its folder or its
    /// checkpoint.pgae): networks, Adam state and normalizer statistics; everything else,
    /// the learning-rate schedule included, is this run's. For a curriculum (one opponent, then
    /// another) or fine-tuning; the spaces and the network fields must match.
    #[arg(long, conflicts_with = "resume", value_name = "RUN")]
    pub init_from: Option<PathBuf>,
    /// Write a checkpoint every this many iterations (0: only at the end and on Ctrl-C).
    #[arg(long, default_value_t = 20)]
    pub checkpoint_every: u64,
    /// burn device for the networks.
    #[arg(long, value_enum, default_value_t = DeviceKind::Flex)]
    pub device: DeviceKind,
    /// Step the environments on a thread pool: `auto` does for MuJoCo tasks with 4 or more
    /// envs on a machine with 2+ cores (where it pays off), not for the classic envs (whose
    /// steps take microseconds); `--threads` alone is `on`. Results are identical either way.
    /// Also applies to --resume.
    #[arg(long, value_enum, default_value_t = Threads::Auto, num_args = 0..=1, default_missing_value = "on")]
    pub threads: Threads,
    /// No progress bar (log lines instead).
    #[arg(long)]
    pub quiet: bool,
    /// Where events go, by name (comma-separated): `csv` (metrics.csv in the run folder),
    /// `progress` (the progress bar), `rerun=TARGET` (TARGET as for --rerun).
    #[arg(long, value_delimiter = ',', default_value = "csv,progress")]
    pub sink: Vec<SinkSpec>,
    /// Stream to Rerun: `spawn` (start the viewer), `connect[=HOST:PORT]`, `save=FILE.rrd`
    /// (headless) or `tee=FILE.rrd` (viewer and file). Same as adding `--sink rerun=TARGET`.
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rerun: Option<pgae::telemetry::rerun_sink::RerunTarget>,
    /// Draw env 0 in Rerun every this many of its steps (0: never).
    #[arg(long, default_value_t = 5)]
    pub render_every: u64,
    #[command(flatten)]
    pub hp: PpoOverrides,
}

/// One output of a run, named as on the command line (SB3's output formats by name).
#[derive(Debug, Clone, PartialEq)]
pub enum SinkSpec {
    Csv,
    Progress,
    #[cfg(feature = "rerun")]
    Rerun(pgae::telemetry::rerun_sink::RerunTarget),
}

impl std::str::FromStr for SinkSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.split_once('=') {
            None if s == "csv" => Ok(SinkSpec::Csv),
            None if s == "progress" => Ok(SinkSpec::Progress),
            #[cfg(feature = "rerun")]
            Some(("rerun", target)) => target.parse().map(SinkSpec::Rerun),
            _ => Err(format!(
                "`{s}` is not a sink: use csv, progress or rerun=TARGET (e.g. rerun=save=run.rrd)"
            )),
        }
    }
}

/// The CLI's progress bar (or, with --quiet, a log line every 10 iterations).
pub struct ProgressSink {
    pub bar: ProgressBar,
    quiet: bool,
}

impl ProgressSink {
    pub fn new(total: u64, start: u64, quiet: bool) -> Self {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} steps  {msg}",
                )
                .unwrap()
                .progress_chars("=> "),
            );
            b
        };
        bar.set_position(start);
        Self { bar, quiet }
    }
}

impl EventSink for ProgressSink {
    fn log(&mut self, e: &Event) {
        match e {
            Event::Iteration(m) => {
                self.bar.set_position(m.global_step);
                let wins = m
                    .win_rate_last100
                    .map(|w| format!("  won(last 100) {:.0} %", 100.0 * w))
                    .unwrap_or_default();
                self.bar.set_message(format!(
                    "{:.0} sps  ε {}  return(last 20) {}{wins}",
                    m.sps,
                    m.next_partial,
                    m.mean_return_last20
                        .map(|r| format!("{r:.1}"))
                        .unwrap_or_else(|| "-".into())
                ));
                if self.quiet && m.iteration.is_multiple_of(10) {
                    tracing::info!(iteration = m.iteration, step = m.global_step, sps = m.sps as u64, ret = ?m.mean_return_last20, won = ?m.win_rate_last100, partial = m.next_partial, "progress");
                }
            }
            Event::Warning(w) => self.bar.println(format!("warning: {w}")),
            _ => {}
        }
    }
}

/// How [`drive`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Finished,
    Interrupted,
}

/// Trains until the budget is reached or `stop` is set, logging every event into `sinks`,
/// checkpointing into `dir` every `checkpoint_every` iterations, at the end and when
/// stopped. A failure keeps the last good checkpoint, writes `error.txt` and returns the error.
pub fn drive(
    t: &mut Trainer,
    dir: &RunDir,
    sinks: &mut FanOut,
    checkpoint_every: u64,
    stop: &AtomicBool,
) -> Result<Outcome> {
    let events = t.events();
    let mut last_ckpt = t.iteration();
    // A write that fails (a full disk) stops the run before anything newer than the last
    // checkpoint is claimed: the checkpoint is written only after every metrics row before it
    // is on disk, and each file is replaced whole (write_atomic), so the last checkpoint and
    // the rows up to it stay intact and `--resume` goes on from there.
    let save = |t: &Trainer, sinks: &mut FanOut| -> Result<()> {
        let (record, others) = sinks.flush_split();
        for e in others {
            tracing::warn!("{e}");
        }
        record
            .map_err(anyhow::Error::msg)
            .and_then(|()| dir.save(t, events.dropped()))
            .map_err(|e| {
                anyhow::anyhow!(
                    "{e:#}: stopped at iteration {} without saving it; the last checkpoint and \
                     every metrics row before it are intact in {}: free some space (or fix the \
                     cause) and continue with `pgae train --resume {}`",
                    t.iteration(),
                    dir.path.display(),
                    dir.path.display()
                )
            })
    };
    loop {
        let status = t.step_for(Duration::from_millis(100));
        sinks.drain(&events);
        if let Err(e) = status {
            // Keep the last good checkpoint: do not overwrite it with a diverged model.
            let _ = sinks.flush();
            let msg = format!("{e}; the last good checkpoint is in {}", dir.path.display());
            dir.write_error(&msg);
            bail!(msg);
        }
        if stop.load(Ordering::SeqCst) {
            t.finish_pending_update()?;
            sinks.drain(&events);
            save(t, sinks)?;
            return Ok(Outcome::Interrupted);
        }
        if status? == Status::Finished {
            save(t, sinks)?;
            return Ok(Outcome::Finished);
        }
        if checkpoint_every > 0
            && t.iteration() >= last_ckpt + checkpoint_every
            && t.can_checkpoint()
        {
            save(t, sinks)?;
            last_ckpt = t.iteration();
        }
    }
}

/// A new trainer for `args` in a fresh run folder, or the resumed one, with the folder's lock
/// (held until the run ends) and whether it was resumed.
fn open_run(args: &TrainArgs) -> Result<(Trainer, RunDir, bool, FolderLock)> {
    match &args.resume {
        Some(path) => {
            let (t, dir, lock) = resume_run(args, RunDir::new(path))?;
            Ok((t, dir, true, lock))
        }
        None => {
            let (t, dir, lock) = new_run(args)?;
            Ok((t, dir, false, lock))
        }
    }
}

/// `--resume DIR`: the run's trainer from its checkpoint, with the new budgets, once this
/// process holds the folder (one process per run: a second `--resume`, or a sweep training it,
/// is refused).
fn resume_run(args: &TrainArgs, dir: RunDir) -> Result<(Trainer, RunDir, FolderLock)> {
    if let Some(owner) = super::sweep::live_owner(&dir.path.join(".running")) {
        bail!(
            "{} is being trained by {owner} (a sweep; its .running heartbeat is fresh): \
             wait for it or stop it",
            dir.path.display()
        );
    }
    if !dir.path.is_dir() {
        bail!(
            "cannot resume {}: no such folder (--resume takes the folder a run wrote: \
             `pgae train --out DIR`, runs/<env>-<seed>-<time>/ by default)",
            dir.path.display()
        );
    }
    let lock = FolderLock::acquire(
        &dir.path,
        &format!("pgae train --resume {}", dir.path.display()),
    )?;
    let mut t = dir.load()?;
    let hp = PpoOverrides {
        total_steps: None,
        cpu_budget_s: None,
        ..args.hp.clone()
    };
    if hp != PpoOverrides::default() {
        bail!(
            "--resume keeps the run's own hyperparameters; only the budgets (--total-steps, \
             --cpu-budget-s: the new totals) can be given"
        );
    }
    t.set_budgets(&PpoOverrides {
        total_steps: args.hp.total_steps,
        cpu_budget_s: args.hp.cpu_budget_s,
        ..Default::default()
    })?;
    let (env, n) = (t.run_config().env_id.clone(), t.config().num_envs);
    t.set_threads(args.threads.resolve(&env, n));
    if let Some(f) = t.resumed_fresh {
        outln!("{}", run_dir::fresh_games_note(f));
    }
    Ok((t, dir, lock))
}

/// Refuses a folder that already holds a run (`--out` pointed at one by mistake).
fn refuse_a_held_folder(dir: &RunDir) -> Result<()> {
    if dir.has_checkpoint() {
        bail!(
            "{} already holds a run; continue it with `--resume {}` or choose another --out",
            dir.path.display(),
            dir.path.display()
        );
    }
    Ok(())
}

/// A new run: its configuration resolved and its trainer built, then its folder created
/// and locked.
fn new_run(args: &TrainArgs) -> Result<(Trainer, RunDir, FolderLock)> {
    let env_args: pgae::env::EnvArgs = args.env_arg.iter().cloned().collect();
    pgae::env::make_with(&args.env, &env_args, 0)?;
    let toml = match &args.config {
        Some(p) => {
            Some(std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        }
        None => None,
    };
    let cfg =
        PpoConfig::resolve(&args.env, args.preset, toml.as_deref(), &args.hp).map_err(|e| {
            match &args.config {
                Some(p) => anyhow::anyhow!("{}: {e}", p.display()),
                None => anyhow::anyhow!("{e}"),
            }
        })?;
    let dir = RunDir::new(
        args.out
            .clone()
            .unwrap_or_else(|| run_dir::default_path(&args.env, cfg.seed)),
    );
    // Before the (possibly slow) build, so a mistaken --out is said at once.
    refuse_a_held_folder(&dir)?;
    let config_toml = run_dir::config_toml(&args.env, &env_args, args.init_from.as_deref(), &cfg)?;
    let mut run = RunConfig::new(&args.env, cfg);
    run.env_args = env_args;
    run.device = args.device;
    run.threads = args.threads.resolve(&args.env, run.ppo.num_envs);
    let mut t = Trainer::new(run)?;
    if let Some(from) = &args.init_from {
        run_dir::warm_start(&mut t, from)?;
    }
    // The folder only once the run can start, and only by the process that holds its lock:
    // a second `pgae train` racing this one to an empty folder is refused before it writes.
    std::fs::create_dir_all(&dir.path)
        .with_context(|| format!("creating {}", dir.path.display()))?;
    let lock = FolderLock::acquire(
        &dir.path,
        &format!("pgae train --out {}", dir.path.display()),
    )?;
    // Again under the lock: a racing `pgae train` may have written its run meanwhile.
    refuse_a_held_folder(&dir)?;
    dir.create(&config_toml)?;
    Ok((t, dir, lock))
}

pub fn run(args: TrainArgs) -> Result<()> {
    let (mut trainer, dir, resumed, _lock) = open_run(&args)?;
    trainer.checkpoint_path = Some(dir.checkpoint());
    #[allow(unused_mut)]
    let mut specs = args.sink.clone();
    #[cfg(feature = "rerun")]
    if let Some(t) = &args.rerun {
        specs.push(SinkSpec::Rerun(t.clone()));
    }
    let mut sinks = FanOut::new();
    let mut progress_bar = None;
    for spec in &specs {
        match spec {
            SinkSpec::Csv => sinks.push(Box::new(
                dir.metrics_sink(resumed.then(|| trainer.iteration()))?,
            )),
            SinkSpec::Progress => {
                let p = ProgressSink::new(
                    trainer.config().total_steps as u64,
                    trainer.global_step(),
                    args.quiet,
                );
                progress_bar = Some(p.bar.clone());
                sinks.push(Box::new(p));
            }
            #[cfg(feature = "rerun")]
            SinkSpec::Rerun(target) => {
                trainer.render_every = args.render_every;
                sinks.push(Box::new(
                    pgae::telemetry::rerun_sink::RerunLogger::new(
                        target,
                        &trainer.run_config().env_id,
                        pgae::telemetry::rerun_sink::LogOptions {
                            games: trainer.has_games(),
                            ..pgae::telemetry::rerun_sink::LogOptions::for_run(
                                trainer.config().num_envs,
                                trainer.config().horizon,
                            )
                        },
                    )
                    .map_err(|e| anyhow::anyhow!(e))?,
                ));
            }
        }
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    tracing::info!(env = %trainer.run_config().env_id, out = %dir.path.display(), "training");
    let outcome = drive(
        &mut trainer,
        &dir,
        &mut sinks,
        args.checkpoint_every,
        &interrupted,
    );
    if let Some(b) = &progress_bar {
        b.abandon();
    }
    if outcome? == Outcome::Interrupted {
        eprintln!(
            "interrupted: checkpoint saved; continue with `pgae train --resume {}`",
            dir.path.display()
        );
        return Ok(());
    }
    let wall = trainer.wall_s();
    outln!(
        "{}: {} steps, {} episodes, {} iterations in {:.1} s ({:.0} steps/s); mean return of the last 20 episodes: {}",
        trainer.run_config().env_id,
        trainer.global_step(),
        trainer.episodes(),
        trainer.iteration(),
        wall,
        trainer.global_step() as f64 / wall.max(1e-9),
        trainer
            .mean_return_last(20)
            .map(|r| format!("{r:.2}"))
            .unwrap_or_else(|| "n/a".into())
    );
    outln!(
        "wrote {}/{{metrics.csv,summary.json,checkpoint.pgae,config.toml}}",
        dir.path.display()
    );
    Ok(())
}

/// Whether the envs step on a thread pool (`--threads`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Threads {
    /// On for native-only (MuJoCo) envs with ≥ 4 copies on ≥ 2 cores, else off.
    Auto,
    On,
    Off,
}

impl Threads {
    pub fn resolve(self, env_id: &str, num_envs: usize) -> bool {
        match self {
            Threads::On => true,
            Threads::Off => false,
            Threads::Auto => {
                let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
                num_envs >= 4
                    && cores >= 2
                    && pgae::env::registry()
                        .iter()
                        .any(|e| e.id == env_id && e.native_only)
            }
        }
    }
}

#[cfg(test)]
mod threads_tests {
    use super::Threads;

    #[test]
    fn auto_pools_only_native_envs_with_several_copies() {
        assert!(!Threads::Auto.resolve("CartPole-v1", 32));
        assert!(Threads::On.resolve("CartPole-v1", 1));
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        #[cfg(feature = "mujoco")]
        {
            assert_eq!(Threads::Auto.resolve("Hopper-v5", 8), cores >= 2);
            assert!(!Threads::Auto.resolve("Hopper-v5", 1));
            assert!(!Threads::Off.resolve("Hopper-v5", 32));
        }
        let _ = cores;
    }
}

#[cfg(test)]
mod drive_tests {
    use super::{RunDir, drive};
    use pgae::events::FanOut;
    use pgae::ppo::PpoConfig;
    use pgae::telemetry::MetricsCsv;
    use pgae::trainer::{RunConfig, Trainer};
    use std::sync::atomic::AtomicBool;

    /// A metrics row that cannot be written (here every write: `metrics.csv` is /dev/full)
    /// stops the run before its next checkpoint, which would claim that row: before, the
    /// failure was a warning and the checkpoint was written anyway, so a `--resume` from it
    /// would have gone on with those rows lost for good.
    #[test]
    fn a_failed_metrics_write_stops_the_run_before_the_checkpoint_that_would_claim_it() {
        let path = std::env::temp_dir().join(format!("pgae-drive-full-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap();
        let run = RunDir::new(&path);
        std::os::unix::fs::symlink("/dev/full", run.metrics()).unwrap();
        let mut cfg = PpoConfig::for_env("CartPole-v1");
        cfg.num_envs = 2;
        cfg.horizon = 16;
        cfg.partial = pgae::gae::PartialRule::Fixed(8);
        cfg.hidden = 8;
        cfg.total_steps = 256;
        let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
        let mut sinks = FanOut::new();
        sinks.push(Box::new(MetricsCsv::append(&run.metrics()).unwrap()));
        let r = drive(&mut t, &run, &mut sinks, 1, &AtomicBool::new(false));
        let e = match r {
            Ok(_) => panic!("the run must stop"),
            Err(e) => format!("{e:#}"),
        };
        assert!(e.contains("No space left on device"), "{e}");
        assert!(
            e.contains("stopped at iteration") && e.contains("--resume"),
            "{e}"
        );
        assert!(
            !run.checkpoint().exists(),
            "a checkpoint was written past metrics rows that never reached the disk"
        );
        std::fs::remove_dir_all(&path).unwrap();
    }
}
