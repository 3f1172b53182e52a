//! `pgae sweep`: a grid of runs (see `pgae::sweep`) in one folder, run on this machine as
//! child processes (`--jobs N` at a time) or on a Slurm cluster as one job array. Both
//! backends run each cell with `pgae sweep run-one DIR --index i`, and one rule, read from
//! the run folders alone, says where each run stands (`pgae sweep status DIR`):
//!
//! * done: `summary.json` says `complete`;
//! * failed: `error.txt` exists;
//! * running: `.running` exists and was touched in the last 10 minutes;
//! * interrupted: a checkpoint but none of the above (the next start resumes it);
//! * pending: nothing yet.

mod local;
mod slurm;

use super::run_dir::RunDir;
use super::train::{Outcome, drive};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use pgae::events::{Event, EventSink, FanOut};
use pgae::sweep::{Cell, Grid};
use pgae::trainer::{RunConfig, Trainer, write_atomic};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// The sweep file (TOML: lists of env, horizon, partial, seed, preset, any PpoConfig field).
    pub file: Option<PathBuf>,
    /// The sweep folder: one run folder per cell, named like `Hopper-v5/horizon512-partial256/seed3`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs at a time on this machine (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where the runs go.
    #[arg(long, value_enum, default_value_t = Backend::Local)]
    pub backend: Backend,
    /// Slurm: the partition (default: the cluster's default).
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm: the time limit of each run, HH:MM:SS.
    #[arg(long)]
    pub time: Option<String>,
    /// Slurm: CPUs per run.
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// Slurm: runs at a time (the array's `%K`).
    #[arg(long)]
    pub max_parallel: Option<usize>,
    /// Slurm: write the batch script and print the sbatch command without submitting.
    #[arg(long)]
    pub dry_run: bool,
    /// Slurm: submit and return without waiting for the array to finish.
    #[arg(long)]
    pub no_wait: bool,
    /// Use a sweep folder that holds another sweep file (its finished runs are kept).
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Run one cell of a sweep folder (what each local job and each Slurm array task runs).
    RunOne {
        dir: PathBuf,
        #[arg(long)]
        index: usize,
    },
    /// Where each run of a sweep folder stands, from its run folders alone.
    Status { dir: PathBuf },
    /// Evaluate every finished run of a sweep folder deterministically (`pgae eval` on each:
    /// `eval.json` in its folder, read by `pgae report`); runs evaluated already are skipped.
    Eval {
        dir: PathBuf,
        /// Episodes per run.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Seed of the first episode.
        #[arg(long, default_value_t = 1_000_000)]
        seed: u64,
        /// Evaluate again runs that have an eval.json (eval-vs.json with --vs).
        #[arg(long)]
        again: bool,
        /// microRTS: play these bots instead (comma-separated, as `pgae eval --vs`), --games
        /// games each, actions sampled: `eval-vs.json` in each run folder, which a study's
        /// `eval_win_rate` metric reads.
        #[arg(long, value_delimiter = ',')]
        vs: Vec<String>,
        /// Games per bot with --vs.
        #[arg(long, default_value_t = 100)]
        games: usize,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    Local,
    Slurm,
}

const SWEEP_FILE: &str = "sweep.toml";
use pgae::experiments::GRID_FILE;
pub use pgae::experiments::RunState;

/// The completion rule shared by both backends (`pgae::experiments::run_state`).
pub fn run_state(dir: &RunDir) -> RunState {
    pgae::experiments::run_state(&dir.path)
}

pub fn load_grid(dir: &Path) -> Result<Grid> {
    pgae::experiments::load_grid(dir).map_err(anyhow::Error::msg)
}

/// Runs named as before run folders spelled out their fields (`T512-e256` for
/// `horizon512-partial256`) keep their folders: a sweep folder begun under the old names resumes
/// in them, and an `init_from` finds its first stage's run there.
fn adopt_legacy_names(grid: &mut Grid, dir: &Path) {
    use pgae::sweep::legacy_name;
    for c in &mut grid.cells {
        if !dir.join(&c.name).exists()
            && let Some(old) = legacy_name(&c.name)
            && dir.join(&old).exists()
        {
            c.name = old;
        }
        if let Some(from) = &c.init_from
            && !super::run_dir::checkpoint_of(Path::new(from)).is_file()
            && let Some(old) = legacy_name(from)
            && super::run_dir::checkpoint_of(Path::new(&old)).is_file()
        {
            c.init_from = Some(old);
        }
    }
}

/// Expands the sweep file into `dir` (grid.json and a copy of the file), refusing a folder
/// that holds another sweep unless `force`.
fn prepare(file: &Path, dir: &Path, force: bool) -> Result<Grid> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let mut grid =
        pgae::sweep::expand(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    adopt_legacy_names(&mut grid, dir);
    // A curriculum's second stage: every cell's first-stage run must be there before any
    // starts. Relative paths are the caller's working folder's (local jobs inherit it, Slurm
    // tasks start in the submitting folder).
    for c in &grid.cells {
        if let Some(from) = &c.init_from
            && !super::run_dir::checkpoint_of(Path::new(from)).is_file()
        {
            bail!(
                "{}: {} starts from {from}, which holds no {} (seen from {}): run the first \
                     stage's sweep to the end first (its runs keep their checkpoints)",
                file.display(),
                c.name,
                pgae::experiments::CHECKPOINT_FILE,
                std::env::current_dir()?.display()
            );
        }
    }
    let old = dir.join(SWEEP_FILE);
    if let Ok(prev) = std::fs::read_to_string(&old)
        && prev != text
        && !force
    {
        bail!(
            "{} holds another sweep (its {SWEEP_FILE} differs from {}): choose another --out, or pass --force to reuse it",
            dir.display(),
            file.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_atomic(&old, text.as_bytes())?;
    write_atomic(
        &dir.join(GRID_FILE),
        serde_json::to_string_pretty(&grid)?.as_bytes(),
    )?;
    Ok(grid)
}

pub fn run(args: SweepArgs) -> Result<()> {
    match args.command {
        Some(SweepCommand::RunOne { dir, index }) => return run_one(&dir, index),
        Some(SweepCommand::Status { dir }) => return status(&dir).map(|_| ()),
        Some(SweepCommand::Eval {
            dir,
            episodes,
            seed,
            again,
            vs,
            games,
        }) => return eval_all(&dir, episodes, seed, again, &vs, games),
        None => {}
    }
    let file = args
        .file
        .clone()
        .context("give a sweep file: `pgae sweep FILE --out DIR` (or `pgae sweep status DIR`)")?;
    let out = args
        .out
        .clone()
        .context("give the sweep folder with --out DIR")?;
    if args.backend == Backend::Local {
        let slurm_only = [
            ("--partition", args.partition.is_some()),
            ("--time", args.time.is_some()),
            ("--max-parallel", args.max_parallel.is_some()),
            ("--dry-run", args.dry_run),
            ("--no-wait", args.no_wait),
            ("--cpus-per-task", args.cpus_per_task != 1),
        ];
        if let Some((flag, _)) = slurm_only.iter().find(|(_, set)| *set) {
            bail!("{flag} is a Slurm option: add `--backend slurm`, or drop {flag} to run here");
        }
    }
    // One sweep per folder: a second `pgae sweep` on it is refused at once, naming the first.
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let _lock = super::lock::FolderLock::acquire(
        &out,
        &format!("pgae sweep {} --out {}", file.display(), out.display()),
    )?;
    let grid = prepare(&file, &out, args.force)?;
    if !grid.skipped.is_empty() {
        outln!(
            "skipped {} cells (ε > T, or listed twice): {}",
            grid.skipped.len(),
            grid.skipped.join(", ")
        );
    }
    match args.backend {
        Backend::Local => local::run(&args, &out, &grid),
        Backend::Slurm => slurm::run(&args, &out, &grid),
    }
}

/// `pgae sweep run-one DIR --index i`: trains cell i to its budget (resuming its checkpoint,
/// skipping it when done). A failure writes `error.txt` and exits non-zero.
fn run_one(dir: &Path, index: usize) -> Result<()> {
    let grid = load_grid(dir)?;
    let cell = grid.cells.get(index).with_context(|| {
        format!(
            "index {index} is outside the grid ({} cells)",
            grid.cells.len()
        )
    })?;
    let rd = RunDir::new(dir.join(&cell.name));
    if run_state(&rd) == RunState::Done {
        outln!("{}: done already", cell.name);
        return Ok(());
    }
    if let Some(h) = super::lock::live_holder(&rd.path) {
        bail!(
            "{} is in use by {}: a second process on the same run would overwrite its \
             checkpoint; wait for it or stop it",
            cell.name,
            h.describe()
        );
    }
    let marker = rd.path.join(".running");
    if let Some(owner) = live_owner(&marker) {
        bail!(
            "{} is being trained by {owner} (its heartbeat {} is fresh): wait for it or stop it; \
             a second process on the same run would overwrite its checkpoint",
            cell.name,
            marker.display()
        );
    }
    let result = train_cell(cell, &rd, &marker);
    let _ = std::fs::remove_file(&marker);
    match &result {
        // Interrupted is not failed: the checkpoint resumes it (status: interrupted).
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {}
        Err(e) => rd.write_error(&format!("{e:#}")),
        Ok(()) => {}
    }
    result
}

/// `pgae sweep eval DIR`.
/// `pgae sweep eval DIR --vs BOTS`: each run's games against `vs`, written as it finishes
/// (an interrupted evaluation keeps the runs done and goes on from the next one).
fn eval_all(
    dir: &Path,
    episodes: usize,
    seed: u64,
    again: bool,
    vs: &[String],
    games: usize,
) -> Result<()> {
    let grid = load_grid(dir)?;
    let (mut done, mut skipped) = (0, 0);
    for c in &grid.cells {
        let rd = RunDir::new(dir.join(&c.name));
        let evaluated = if vs.is_empty() {
            rd.path.join("eval.json").exists()
        } else {
            // eval-vs.json keeps rows of earlier tables: done if every bot asked has one.
            pgae::experiments::VsRecord::read(&rd.path).is_some_and(|r| {
                vs.iter()
                    .all(|b| r.rows.iter().any(|row| &row.opponent == b))
            })
        };
        if run_state(&rd) != RunState::Done || (!again && evaluated) {
            skipped += 1;
            continue;
        }
        if vs.is_empty() {
            let r = super::eval::eval_run(&rd, episodes, seed)
                .with_context(|| format!("evaluating {}", c.name))?;
            outln!(
                "{}: {:.1} ± {:.1} over {} episodes",
                c.name,
                r.mean_return,
                r.std_return,
                r.episodes
            );
        } else {
            outln!("{}:", c.name);
            super::eval::eval_vs(&rd, vs, games, None, &[], seed)
                .with_context(|| format!("evaluating {}", c.name))?;
        }
        done += 1;
    }
    outln!("evaluated {done} runs ({skipped} not finished or evaluated already)");
    Ok(())
}

/// A run stopped by Ctrl-C after writing its checkpoint.
#[derive(Debug)]
struct Interrupted(String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: interrupted (checkpoint saved)", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// What a `.running` heartbeat says: `HOST PID`.
fn owner_tag() -> String {
    format!("{} {}", super::lock::hostname(), std::process::id())
}

/// The process that holds a fresh heartbeat, if another one does: on this host it must still
/// be alive (a killed run's marker does not block its resume); on another host (Slurm) the
/// heartbeat's age decides, as in [`run_state`].
pub(crate) fn live_owner(marker: &Path) -> Option<String> {
    if !pgae::experiments::heartbeat_fresh(marker) {
        return None;
    }
    let tag = std::fs::read_to_string(marker).ok()?;
    let mine = owner_tag();
    let (host, pid) = tag.trim().rsplit_once(' ')?;
    let (my_host, _) = mine.rsplit_once(' ')?;
    if tag.trim() == mine {
        return None;
    }
    if host == my_host && !pid.parse().is_ok_and(super::lock::process_alive) {
        return None;
    }
    Some(format!("process {pid} on {host}"))
}

/// Touches `.running` every iteration (the heartbeat the status rule reads), and prints one
/// `progress STEP TOTAL RETURN` line per iteration for a local parent's progress bars.
struct Heartbeat {
    marker: PathBuf,
    total: u64,
    last: std::time::Instant,
}

impl EventSink for Heartbeat {
    fn log(&mut self, e: &Event) {
        if let Event::Iteration(m) = e {
            if self.last.elapsed() > Duration::from_secs(5) {
                let _ = std::fs::write(&self.marker, owner_tag());
                self.last = std::time::Instant::now();
            }
            outln!(
                "progress {} {} {}",
                m.global_step,
                self.total,
                m.mean_return_last20
                    .map(|r| format!("{r:.1}"))
                    .unwrap_or_else(|| "-".into())
            );
        }
    }
}

fn train_cell(cell: &Cell, rd: &RunDir, marker: &Path) -> Result<()> {
    let resumed = rd.has_checkpoint();
    let mut t = if resumed {
        let _ = std::fs::remove_file(rd.error());
        let t = rd.load()?;
        if let Some(f) = t.resumed_fresh {
            outln!("{}: {}", cell.name, super::run_dir::fresh_games_note(f));
        }
        t
    } else {
        rd.create(&super::run_dir::config_toml(
            &cell.env,
            &cell.env_args,
            cell.init_from.as_deref().map(Path::new),
            &cell.config,
        )?)?;
        // One core per run: the sweep runs several at a time.
        let mut run = RunConfig::new(&cell.env, cell.config.clone());
        run.env_args = cell.env_args.clone();
        let mut t = Trainer::new(run)?;
        if let Some(from) = &cell.init_from {
            super::run_dir::warm_start(&mut t, Path::new(from))?;
        }
        t
    };
    std::fs::write(marker, owner_tag())?;
    t.checkpoint_path = Some(rd.checkpoint());
    let mut sinks = FanOut::new()
        .with(rd.metrics_sink(resumed.then(|| t.iteration()))?)
        .with(Heartbeat {
            marker: marker.to_path_buf(),
            total: t.config().total_steps as u64,
            last: std::time::Instant::now(),
        });
    let stop = Arc::new(AtomicBool::new(false));
    {
        let flag = stop.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    match drive(&mut t, rd, &mut sinks, 20, &stop)? {
        Outcome::Finished => {
            outln!("{}: finished", cell.name);
            Ok(())
        }
        Outcome::Interrupted => Err(Interrupted(cell.name.clone()).into()),
    }
}

/// Prints the state of every run; returns (done, failed, other).
fn status(dir: &Path) -> Result<(usize, usize, usize)> {
    let grid = load_grid(dir)?;
    let (mut done, mut failed, mut other) = (0, 0, 0);
    outln!("{:<12} {:>10}  run", "state", "steps");
    for c in &grid.cells {
        let rd = RunDir::new(dir.join(&c.name));
        let st = run_state(&rd);
        match st {
            RunState::Done => done += 1,
            RunState::Failed => failed += 1,
            _ => other += 1,
        }
        let steps = rd
            .read_summary()
            .map(|s| s.total_steps.to_string())
            .unwrap_or_else(|_| "-".into());
        let why = if st == RunState::Failed {
            std::fs::read_to_string(rd.error())
                .map(|e| format!("  ({})", e.lines().next().unwrap_or("").trim()))
                .unwrap_or_default()
        } else {
            String::new()
        };
        outln!("{:<12} {:>10}  {}{why}", st.label(), steps, c.name);
    }
    outln!(
        "{} runs: {done} done, {failed} failed, {other} pending, running or interrupted",
        grid.cells.len()
    );
    Ok((done, failed, other))
}
