//! `pgae bench`: throughput split into env, inference, GAE and update time, and (optionally)
//! the same run with Rerun logging, as a ratio against the run without, in one process.

use anyhow::Result;
use clap::Args;
use pgae::events::{EventSink, FanOut};
use pgae::ppo::{PpoConfig, PpoOverrides, Preset};
use pgae::trainer::{RunConfig, Status, Trainer};
use std::time::Duration;

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Environment id.
    #[arg(long, default_value = "CartPole-v1")]
    pub env: String,
    /// Hyperparameter set (default: the environment's tuned defaults).
    #[arg(long)]
    pub preset: Option<Preset>,
    /// A TOML file of hyperparameters, applied over the preset or the env defaults.
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// Environment steps to train for.
    #[arg(long, default_value_t = 50_000)]
    pub steps: usize,
    /// Step the environments on a thread pool (`auto`: as `pgae train --threads`).
    #[arg(long, value_enum, default_value_t = super::train::Threads::Auto, num_args = 0..=1, default_missing_value = "on")]
    pub threads: super::train::Threads,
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
    let toml = match &args.config {
        Some(p) => Some(std::fs::read_to_string(p)?),
        None => None,
    };
    let mut hp = args.hp.clone();
    hp.total_steps = Some(args.steps);
    let cfg = PpoConfig::resolve(&args.env, args.preset, toml.as_deref(), &hp)
        .map_err(anyhow::Error::msg)?;
    let mut run = RunConfig::new(&args.env, cfg);
    run.threads = args.threads.resolve(&args.env, run.ppo.num_envs);
    let t = bench_run(run.clone(), 0, &mut FanOut::new())?;
    let wall = t.wall_s();
    let tm = t.timings();
    let other = (wall - tm.env_s - tm.inference_s - tm.gae_s - tm.update_s).max(0.0);
    outln!(
        "{}: {} steps in {:.2} s = {:.0} steps/s (networks on up to {} threads, rayon's pool: \
         RAYON_NUM_THREADS sets it; envs {})",
        args.env,
        t.global_step(),
        wall,
        t.global_step() as f64 / wall,
        rayon::current_num_threads(),
        if run.threads {
            "on the thread pool"
        } else {
            "sequential"
        }
    );
    outln!("{:<12} {:>9} {:>7}", "part", "seconds", "share");
    for (name, s) in [
        ("env", tm.env_s),
        ("inference", tm.inference_s),
        ("gae", tm.gae_s),
        ("update", tm.update_s),
        ("other", other),
    ] {
        outln!("{name:<12} {s:>9.3} {:>6.1}%", 100.0 * s / wall);
    }
    #[cfg(feature = "mujoco")]
    if let Some(task) = pgae::env::mujoco::Task::ALL
        .into_iter()
        .find(|t| t.id() == args.env)
    {
        // The ceiling: bare physics on every core, measured now on this machine.
        let (_, bare) = pgae::env::mujoco::step_rates(task, 4_000, 3)?;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let sps = t.global_step() as f64 / wall;
        outln!(
            "bare mj_step x frame_skip on this model: {bare:.0} steps/s on one thread; this run \
             = {:.2}x one thread's, {:.2}x of {cores} cores' ({:.0} steps/s)",
            sps / bare,
            sps / (bare * cores as f64),
            bare * cores as f64
        );
        // The env part alone (what the pool does while the networks wait): its steps over its
        // seconds, against the same ceiling.
        if tm.env_s > 0.0 {
            let env_sps = t.global_step() as f64 / tm.env_s;
            outln!(
                "the env part alone: {env_sps:.0} steps/s = {:.2}x of {cores} cores' bare physics \
                 (the rest of the run is the networks and GAE, which a synchronous PPO cannot \
                 overlap with stepping)",
                env_sps / (bare * cores as f64)
            );
        }
    }
    #[cfg(feature = "rerun")]
    let base = t.global_step() as f64 / wall;
    #[cfg(feature = "rerun")]
    if let Some(target) = &args.rerun {
        let log =
            pgae::telemetry::rerun_sink::RerunLogger::new(target, &args.env, Default::default())
                .map_err(|e| anyhow::anyhow!(e))?;
        let mut sinks = FanOut::new().with(log);
        let logged = bench_run(run.clone(), 5, &mut sinks)?;
        let _ = sinks.flush();
        let b = logged.global_step() as f64 / logged.wall_s();
        outln!(
            "with Rerun logging ({target:?}): {b:.0} steps/s = {:.3}× the run without logging",
            b / base
        );
    }
    #[cfg(feature = "rerun")]
    if args.memory_rrd {
        let mut log =
            pgae::telemetry::rerun_sink::RerunLogger::in_memory(&args.env, Default::default());
        let logged = bench_run(run, 4, &mut log)?;
        let start = std::time::Instant::now();
        let bytes = log.to_rrd_bytes().map_err(|e| anyhow::anyhow!(e))?;
        let encode_s = start.elapsed().as_secs_f64();
        let b = logged.global_step() as f64 / logged.wall_s();
        let m = log.memory().expect("an in-memory logger");
        outln!(
            "with the in-memory recording: {b:.0} steps/s = {:.3}× the run without logging; \
             {} rows, {:.1} MiB of chunks, .rrd {:.1} MiB encoded in {encode_s:.2} s",
            b / base,
            m.rows(),
            m.approx_bytes() as f64 / (1u64 << 20) as f64,
            bytes.len() as f64 / (1u64 << 20) as f64,
        );
    }
    Ok(())
}

/// Trains `run` to its budget, every event into `sink`.
fn bench_run(run: RunConfig, render_every: u64, sink: &mut dyn EventSink) -> Result<Trainer> {
    let mut t = Trainer::new(run)?;
    t.render_every = render_every;
    let events = t.events();
    loop {
        let status = t.step_for(Duration::from_millis(200))?;
        for e in events.drain() {
            sink.log(&e);
        }
        if status == Status::Finished {
            return Ok(t);
        }
    }
}
