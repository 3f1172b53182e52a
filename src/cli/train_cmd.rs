//! `pgae train`, `pgae eval` and `pgae bench`.

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pgae::ppo::{DeviceKind, PpoConfig, PpoOverrides, Preset};
use pgae::trainer::{
    CommandSender, Event, EventQueue, IterationMetrics, RunConfig, Status, Trainer, write_atomic,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Environment id (`pgae envs` lists them).
    #[arg(long, default_value = "CartPole-v1")]
    pub env: String,
    /// Start from a named hyperparameter set instead of the environment's tuned defaults.
    #[arg(long)]
    pub preset: Option<Preset>,
    /// A TOML file of hyperparameters, applied over the preset or the env defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: config.toml, metrics.csv, summary.json, checkpoint.pgae
    /// (default: runs/<env>-<seed>-<unix time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint (with --total-steps: the new
    /// total).
    #[arg(long, conflicts_with_all = ["preset", "config", "out"])]
    pub resume: Option<PathBuf>,
    /// Write a checkpoint every this many iterations (0: only at the end and on Ctrl-C).
    #[arg(long, default_value_t = 20)]
    pub checkpoint_every: u64,
    /// burn device for the networks.
    #[arg(long, value_enum, default_value_t = DeviceKind::Flex)]
    pub device: DeviceKind,
    /// Step the environments on a thread pool (pays off for MuJoCo, not for the classics).
    #[arg(long)]
    pub threads: bool,
    /// No progress bar (logs instead).
    #[arg(long)]
    pub quiet: bool,
    /// Stream to Rerun: `spawn` (start the viewer), `connect[=HOST:PORT]`, `save=FILE.rrd`
    /// (headless) or `tee=FILE.rrd` (viewer and file).
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rerun: Option<pgae::telemetry::rerun_sink::RerunTarget>,
    /// Draw env 0 in Rerun every this many of its steps (0: never).
    #[arg(long, default_value_t = 5)]
    pub render_every: u64,
    #[command(flatten)]
    pub hp: PpoOverrides,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    env: &'a str,
    total_steps: u64,
    episodes: u64,
    iterations: u64,
    mean_return_last20: Option<f64>,
    best_mean_return_last20: Option<f64>,
    wall_s: f64,
    sps: f64,
    horizon: usize,
    partial: usize,
    seed: u64,
    skipped_minibatches: u64,
    dropped_events: u64,
}

fn build_config(args: &TrainArgs) -> Result<PpoConfig> {
    let mut cfg = match args.preset {
        Some(p) => PpoConfig::preset(p),
        None => PpoConfig::for_env(&args.env),
    };
    if let Some(path) = &args.config {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        cfg = cfg
            .merge_toml(&text)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    // --partial defaults to T when only --horizon is given (plain PPO at the new length).
    if let (Some(h), None) = (args.hp.horizon, args.hp.partial)
        && cfg.partial == cfg.horizon
    {
        cfg.partial = h;
    }
    args.hp.apply(&mut cfg);
    cfg.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(cfg)
}

fn write_metrics(path: &Path, rows: &[IterationMetrics]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

fn save_all(t: &Trainer, out: &Path, best: Option<f64>, dropped: u64) -> Result<()> {
    let bytes = t.checkpoint_bytes()?;
    write_atomic(&out.join("checkpoint.pgae"), &bytes).context("writing the checkpoint")?;
    write_metrics(&out.join("metrics.csv"), t.history())?;
    let wall = t.wall_s();
    let s = Summary {
        env: &t.run_config().env_id,
        total_steps: t.global_step(),
        episodes: t.episodes(),
        iterations: t.iteration(),
        mean_return_last20: t.mean_return_last(20),
        best_mean_return_last20: best,
        wall_s: wall,
        sps: t.global_step() as f64 / wall.max(1e-9),
        horizon: t.config().horizon,
        partial: t.config().partial,
        seed: t.config().seed,
        skipped_minibatches: t
            .history()
            .last()
            .map(|m| m.skipped_minibatches)
            .unwrap_or(0),
        dropped_events: dropped,
    };
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&s)?.as_bytes(),
    )
    .context("writing summary.json")
}

pub fn load_checkpoint(dir: &Path) -> Result<Trainer> {
    let path = dir.join("checkpoint.pgae");
    let bytes = std::fs::read(&path)
        .with_context(|| format!("cannot read {}: is this a pgae run folder?", path.display()))?;
    Trainer::from_checkpoint(&bytes, CommandSender::default(), EventQueue::new(4096))
        .with_context(|| format!("loading {}", path.display()))
}

pub fn run(args: TrainArgs) -> Result<()> {
    let (mut trainer, out) = match &args.resume {
        Some(dir) => {
            let mut t = load_checkpoint(dir)?;
            if let Some(total) = args.hp.total_steps {
                t.set_total_steps(total);
            }
            (t, dir.clone())
        }
        None => {
            pgae::env::make(&args.env)?;
            let cfg = build_config(&args)?;
            let out = args.out.clone().unwrap_or_else(|| {
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs())
                    .unwrap_or(0);
                PathBuf::from(format!("runs/{}-{}-{now}", args.env, cfg.seed))
            });
            if out.join("checkpoint.pgae").exists() {
                bail!(
                    "{} already holds a run; continue it with `--resume {}` or choose another --out",
                    out.display(),
                    out.display()
                );
            }
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            std::fs::write(out.join("config.toml"), toml::to_string(&cfg)?)?;
            let mut run = RunConfig::new(&args.env, cfg);
            run.device = args.device;
            run.threads = args.threads;
            (Trainer::new(run)?, out)
        }
    };
    trainer.checkpoint_path = Some(out.join("checkpoint.pgae"));
    #[cfg(feature = "rerun")]
    let mut rerun = match &args.rerun {
        Some(target) => {
            trainer.render_every = args.render_every;
            Some(
                pgae::telemetry::rerun_sink::RerunLogger::new(
                    target,
                    &trainer.run_config().env_id,
                    Default::default(),
                )
                .map_err(|e| anyhow::anyhow!(e))?,
            )
        }
        None => None,
    };
    let total = trainer.config().total_steps as u64;
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} steps  {msg}")
                .unwrap()
                .progress_chars("=> "),
        );
        b
    };
    bar.set_position(trainer.global_step());
    tracing::info!(env = %trainer.run_config().env_id, out = %out.display(), "training");
    let events = trainer.events();
    let mut best: Option<f64> = trainer
        .history()
        .iter()
        .filter_map(|m| m.mean_return_last20)
        .reduce(f64::max);
    let mut last_ckpt = trainer.iteration();
    loop {
        let status = trainer.step_for(Duration::from_millis(100));
        for e in events.drain() {
            #[cfg(feature = "rerun")]
            if let Some(r) = rerun.as_mut() {
                r.log(&e);
            }
            match e {
                Event::Iteration(m) => {
                    if let Some(r) = m.mean_return_last20 {
                        best = Some(best.map_or(r, |b| b.max(r)));
                    }
                    bar.set_message(format!(
                        "{:.0} sps  return(last 20) {}",
                        m.sps,
                        m.mean_return_last20
                            .map(|r| format!("{r:.1}"))
                            .unwrap_or_else(|| "-".into())
                    ));
                    if args.quiet && m.iteration % 10 == 0 {
                        tracing::info!(iteration = m.iteration, step = m.global_step, sps = m.sps as u64, ret = ?m.mean_return_last20, "progress");
                    }
                }
                Event::Warning(w) => bar.println(format!("warning: {w}")),
                _ => {}
            }
        }
        bar.set_position(trainer.global_step());
        if let Err(e) = status {
            bar.abandon();
            // Keep the last good checkpoint on disk: do not overwrite it with a diverged model.
            let _ = write_metrics(&out.join("metrics.csv"), trainer.history());
            bail!("{e}; the last good checkpoint is in {}", out.display());
        }
        if interrupted.load(Ordering::SeqCst) {
            trainer.finish_pending_update()?;
            save_all(&trainer, &out, best, events.dropped())?;
            #[cfg(feature = "rerun")]
            if let Some(r) = &mut rerun {
                r.flush();
            }
            bar.abandon();
            eprintln!(
                "interrupted: checkpoint saved; continue with `pgae train --resume {}`",
                out.display()
            );
            return Ok(());
        }
        if status? == Status::Finished {
            break;
        }
        if args.checkpoint_every > 0
            && trainer.iteration() >= last_ckpt + args.checkpoint_every
            && trainer.can_checkpoint()
        {
            save_all(&trainer, &out, best, events.dropped())?;
            last_ckpt = trainer.iteration();
        }
    }
    save_all(&trainer, &out, best, events.dropped())?;
    #[cfg(feature = "rerun")]
    if let Some(r) = &mut rerun {
        r.flush();
    }
    bar.finish();
    let wall = trainer.wall_s();
    println!(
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
    println!(
        "wrote {}/{{metrics.csv,summary.json,checkpoint.pgae,config.toml}}",
        out.display()
    );
    Ok(())
}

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

pub fn eval(args: EvalArgs) -> Result<()> {
    let t = load_checkpoint(&args.run)?;
    let res = t.evaluate(args.episodes, args.seed)?;
    for (k, (r, l)) in res.iter().enumerate() {
        println!("episode {k}: return {r:.2}, length {l}");
    }
    let n = res.len().max(1) as f64;
    let mean = res.iter().map(|x| x.0).sum::<f64>() / n;
    let std = (res.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    println!(
        "{}: mean return {mean:.2} ± {std:.2} over {} episodes (deterministic policy)",
        t.run_config().env_id,
        res.len()
    );
    Ok(())
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Environment id.
    #[arg(long, default_value = "CartPole-v1")]
    pub env: String,
    /// Hyperparameter set (default: the environment's tuned defaults).
    #[arg(long)]
    pub preset: Option<Preset>,
    /// Environment steps to train for.
    #[arg(long, default_value_t = 50_000)]
    pub steps: usize,
    /// Step the environments on a thread pool.
    #[arg(long)]
    pub threads: bool,
    /// Also train with Rerun logging to this target (e.g. `save=/tmp/bench.rrd`) and print
    /// its throughput against the run without logging.
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rerun: Option<pgae::telemetry::rerun_sink::RerunTarget>,
    /// Also train logging into an in-memory recording (no threads; what the browser build
    /// does for "Download .rrd"), encode it, and print its throughput against the run without
    /// logging, and the recording's size.
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub memory_rrd: bool,
    #[command(flatten)]
    pub hp: PpoOverrides,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let mut cfg = match args.preset {
        Some(p) => PpoConfig::preset(p),
        None => PpoConfig::for_env(&args.env),
    };
    args.hp.apply(&mut cfg);
    cfg.total_steps = args.steps;
    let mut run = RunConfig::new(&args.env, cfg);
    run.threads = args.threads;
    let t = bench_run(run.clone(), &mut |_| {})?;
    let wall = t.wall_s();
    let tm = t.timings();
    let other = (wall - tm.env_s - tm.inference_s - tm.gae_s - tm.update_s).max(0.0);
    println!(
        "{}: {} steps in {:.2} s = {:.0} steps/s (one thread for the networks)",
        args.env,
        t.global_step(),
        wall,
        t.global_step() as f64 / wall
    );
    println!("{:<12} {:>9} {:>7}", "part", "seconds", "share");
    for (name, s) in [
        ("env", tm.env_s),
        ("inference", tm.inference_s),
        ("gae", tm.gae_s),
        ("update", tm.update_s),
        ("other", other),
    ] {
        println!("{name:<12} {s:>9.3} {:>6.1}%", 100.0 * s / wall);
    }
    #[cfg(feature = "rerun")]
    if let Some(target) = &args.rerun {
        let mut log =
            pgae::telemetry::rerun_sink::RerunLogger::new(target, &args.env, Default::default())
                .map_err(|e| anyhow::anyhow!(e))?;
        let logged = bench_run_with_frames(run.clone(), 5, &mut |e| log.log(e))?;
        log.flush();
        let (a, b) = (
            t.global_step() as f64 / wall,
            logged.global_step() as f64 / logged.wall_s(),
        );
        println!(
            "with Rerun logging ({target:?}): {b:.0} steps/s = {:.3}× the run without logging",
            b / a
        );
    }
    #[cfg(feature = "rerun")]
    if args.memory_rrd {
        let mut log =
            pgae::telemetry::rerun_sink::RerunLogger::in_memory(&args.env, Default::default());
        let logged = bench_run_with_frames(run, 4, &mut |e| log.log(e))?;
        let start = std::time::Instant::now();
        let bytes = log.to_rrd_bytes().map_err(|e| anyhow::anyhow!(e))?;
        let encode_s = start.elapsed().as_secs_f64();
        let (a, b) = (
            t.global_step() as f64 / wall,
            logged.global_step() as f64 / logged.wall_s(),
        );
        let m = log.memory().expect("an in-memory logger");
        println!(
            "with the in-memory recording: {b:.0} steps/s = {:.3}× the run without logging; \
             {} rows, {:.1} MiB of chunks, .rrd {:.1} MiB encoded in {encode_s:.2} s",
            b / a,
            m.rows(),
            m.approx_bytes() as f64 / (1u64 << 20) as f64,
            bytes.len() as f64 / (1u64 << 20) as f64,
        );
    }
    Ok(())
}

fn bench_run(run: RunConfig, sink: &mut dyn FnMut(&Event)) -> Result<Trainer> {
    bench_run_with_frames(run, 0, sink)
}

fn bench_run_with_frames(
    run: RunConfig,
    render_every: u64,
    sink: &mut dyn FnMut(&Event),
) -> Result<Trainer> {
    let mut t = Trainer::new(run)?;
    t.render_every = render_every;
    let events = t.events();
    while t.step_for(Duration::from_millis(200))? != Status::Finished {
        events.drain().iter().for_each(&mut *sink);
    }
    events.drain().iter().for_each(&mut *sink);
    Ok(t)
}
