//! `pgae eval`: the trained policy, deterministic, on fresh environments.

use super::run_dir::RunDir;
use anyhow::{Context, Result};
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
    /// microRTS: play these bots (comma-separated, e.g. CoacAI,Tiamat,MixedBot,WorkerRush,
    /// NaiveMCTS) and print and write (`eval-vs.json`) a win/tie/loss table (paper Fig. 6).
    /// Actions are sampled from the policy, as gym-microrts' evaluation does.
    #[arg(long, value_delimiter = ',')]
    pub vs: Vec<String>,
    /// Games per bot with --vs.
    #[arg(long, default_value_t = 10)]
    pub games: usize,
    /// The map for --vs (default: the run's), e.g. basesWorkers8x8; it must have the run's size.
    #[arg(long)]
    pub map: Option<String>,
    /// Environment arguments for --vs (KEY=VALUE, e.g. max_steps=2000); default: the run's,
    /// without its opponents.
    #[arg(long = "env-arg", value_name = "KEY=VALUE", value_parser = pgae::env::parse_env_arg)]
    pub env_arg: Vec<(String, String)>,
}

pub use pgae::experiments::{VsRecord, VsRow};

/// Plays the run in `dir` against each bot of `bots` and writes `eval-vs.json`.
pub fn eval_vs(
    dir: &RunDir,
    bots: &[String],
    games: usize,
    map: Option<&str>,
    env_args: &[(String, String)],
    seed: u64,
) -> Result<VsRecord> {
    use pgae::events::Outcome;
    let bytes = std::fs::read(dir.checkpoint())
        .with_context(|| format!("cannot read {}", dir.checkpoint().display()))?;
    let t = pgae::trainer::Trainer::policy_from_checkpoint(&bytes)
        .with_context(|| format!("loading {}", dir.checkpoint().display()))?;
    let run = t.run_config().clone();
    let Some((run_map, _)) = pgae::env::split_microrts_id(&run.env_id) else {
        anyhow::bail!(
            "--vs plays microRTS bots; {} is not a microRTS run (evaluate it without --vs)",
            run.env_id
        );
    };
    let map = map.unwrap_or(run_map);
    let mut args: pgae::env::EnvArgs = run.env_args.clone();
    args.remove("opponents");
    if !env_args.is_empty() {
        args = env_args.iter().cloned().collect();
    }
    // Every opponent is checked before the first game (a typo fails now, not after an hour).
    for bot in bots {
        pgae::env::make_with(&pgae::env::microrts_id(map, bot), &args, 0)?;
    }
    // Rows against other bots from an earlier `--vs` of the same policy (same step and seed)
    // stay: a study's games against the training opponent survive a later table of others.
    let rows = match VsRecord::read(&dir.path) {
        Some(old) if old.global_step == t.global_step() && old.seed == seed => old.rows,
        Some(old) => {
            outln!(
                "replacing eval-vs.json (step {}, seed {}): the policy or the seed differ",
                old.global_step,
                old.seed
            );
            vec![]
        }
        None => vec![],
    };
    let mut rec = VsRecord {
        run_env: run.env_id.clone(),
        global_step: t.global_step(),
        seed,
        rows,
    };
    for bot in bots {
        let env = pgae::env::microrts_id(map, bot);
        outln!("playing {bot}: {games} games …");
        let res = t
            .evaluate_on(&env, &args, games, seed, false)
            .with_context(|| format!("playing {bot}"))?;
        let count = |o: Outcome| res.iter().filter(|e| e.outcome == Some(o)).count();
        let n = res.len().max(1) as f64;
        let row = VsRow {
            opponent: bot.clone(),
            env,
            games: res.len(),
            wins: count(Outcome::Win),
            ties: count(Outcome::Tie),
            losses: count(Outcome::Loss),
            win_rate: count(Outcome::Win) as f64 / n,
            mean_return: res.iter().map(|e| e.episode_return).sum::<f64>() / n,
            mean_length: res.iter().map(|e| e.length as f64).sum::<f64>() / n,
        };
        outln!(
            "{:<16} {:>5} games: {:>3} won, {:>3} tied, {:>3} lost (win rate {:.0} %), mean length {:.0}",
            row.opponent,
            row.games,
            row.wins,
            row.ties,
            row.losses,
            100.0 * row.win_rate,
            row.mean_length
        );
        // Written after each bot, so an interrupted table keeps the bots it finished.
        rec.rows.retain(|o| o.env != row.env);
        rec.rows.push(row);
        pgae::trainer::write_atomic(
            &dir.path.join(pgae::experiments::EVAL_VS_FILE),
            serde_json::to_string_pretty(&rec)?.as_bytes(),
        )
        .context("writing eval-vs.json")?;
    }
    Ok(rec)
}

/// Mean and (population) standard deviation of the returns.
pub fn mean_std(res: &[(f64, usize)]) -> (f64, f64) {
    let n = res.len().max(1) as f64;
    let mean = res.iter().map(|x| x.0).sum::<f64>() / n;
    let std = (res.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    (mean, std)
}

pub use pgae::experiments::EvalRecord;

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
    if !args.vs.is_empty() {
        let rec = eval_vs(
            &dir,
            &args.vs,
            args.games,
            args.map.as_deref(),
            &args.env_arg,
            args.seed,
        )?;
        outln!(
            "{} after {} steps; wrote {}",
            rec.run_env,
            rec.global_step,
            dir.path.join("eval-vs.json").display()
        );
        return Ok(());
    }
    let rec = eval_run(&dir, args.episodes, args.seed)?;
    for (k, (r, l)) in rec.returns.iter().zip(&rec.lengths).enumerate() {
        outln!("episode {k}: return {r:.2}, length {l}");
    }
    outln!(
        "{}: mean return {:.2} ± {:.2} over {} episodes (deterministic policy); wrote {}",
        dir.read_summary().map(|s| s.env).unwrap_or_default(),
        rec.mean_return,
        rec.std_return,
        rec.episodes,
        dir.path.join("eval.json").display()
    );
    Ok(())
}
