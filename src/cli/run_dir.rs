//! A run folder, the layout the README documents:
//!
//! | file | what |
//! |---|---|
//! | `config.toml` | the hyperparameters the run started with (a valid `--config` file) |
//! | `metrics.csv` | one row per iteration, appended as the run goes |
//! | `summary.json` | the run's outcome so far (`complete` once its step budget is reached) |
//! | `checkpoint.pgae` | the whole training state (written atomically) |
//! | `bias.json` | mean B_t by position over the recent windows (`gae::BiasSummary`) |
//! | `error.txt` | why the run stopped, if it failed |

use anyhow::{Context, Result};
use pgae::events::{CommandSender, EventQueue};
use pgae::telemetry::MetricsCsv;
use pgae::trainer::{Trainer, write_atomic};
use std::path::PathBuf;

pub use pgae::experiments::Summary;

pub struct RunDir {
    pub path: PathBuf,
}

impl RunDir {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }
    pub fn config(&self) -> PathBuf {
        self.path.join("config.toml")
    }
    pub fn metrics(&self) -> PathBuf {
        self.path.join("metrics.csv")
    }
    pub fn summary(&self) -> PathBuf {
        self.path.join(pgae::experiments::SUMMARY_FILE)
    }
    pub fn checkpoint(&self) -> PathBuf {
        self.path.join(pgae::experiments::CHECKPOINT_FILE)
    }
    pub fn error(&self) -> PathBuf {
        self.path.join("error.txt")
    }

    pub fn has_checkpoint(&self) -> bool {
        self.checkpoint().exists()
    }

    /// Creates the folder for a new run and writes its `config.toml`.
    pub fn create(&self, config_toml: &str) -> Result<()> {
        std::fs::create_dir_all(&self.path)
            .with_context(|| format!("creating {}", self.path.display()))?;
        write_atomic(&self.config(), config_toml.as_bytes()).context("writing config.toml")?;
        let _ = std::fs::remove_file(self.metrics());
        let _ = std::fs::remove_file(self.error());
        Ok(())
    }

    /// The run's trainer from its checkpoint.
    pub fn load(&self) -> Result<Trainer> {
        let path = self.checkpoint();
        let bytes = std::fs::read(&path).with_context(|| {
            format!("cannot read {}: is this a pgae run folder?", path.display())
        })?;
        Trainer::from_checkpoint(&bytes, CommandSender::default(), EventQueue::new(4096))
            .with_context(|| format!("loading {}", path.display()))
    }

    /// The metrics writer; on resume the rows after the checkpoint's iteration are dropped
    /// first (they belong to steps the resumed run will take again).
    pub fn metrics_sink(&self, resume_from: Option<u64>) -> Result<MetricsCsv> {
        if let Some(it) = resume_from {
            MetricsCsv::truncate_after(&self.metrics(), it).map_err(anyhow::Error::msg)?;
        }
        MetricsCsv::append(&self.metrics()).map_err(anyhow::Error::msg)
    }

    pub fn read_summary(&self) -> Result<Summary> {
        Summary::read(&self.path).map_err(anyhow::Error::msg)
    }

    /// Writes the checkpoint, then `summary.json` (both atomically).
    pub fn save(&self, t: &Trainer, dropped_events: u64) -> Result<()> {
        let bytes = t.checkpoint_bytes()?;
        write_atomic(&self.checkpoint(), &bytes).context("writing the checkpoint")?;
        write_atomic(
            &self.path.join("bias.json"),
            serde_json::to_string(&t.bias_recent())?.as_bytes(),
        )
        .context("writing bias.json")?;
        self.write_summary(t, dropped_events)
    }

    pub fn write_summary(&self, t: &Trainer, dropped_events: u64) -> Result<()> {
        let wall = t.wall_s();
        let cfg = t.config();
        let s = Summary {
            env: t.run_config().env_id.clone(),
            total_steps: t.global_step(),
            target_steps: cfg.total_steps as u64,
            complete: t.budget_reached(),
            episodes: t.episodes(),
            iterations: t.iteration(),
            mean_return_last20: t.mean_return_last(20),
            best_mean_return_last20: t.best_mean_return_last20(),
            wall_s: wall,
            cpu_s: t.cpu_s(),
            cpu_budget_s: (cfg.cpu_budget_s > 0.0).then_some(cfg.cpu_budget_s),
            sps: t.global_step() as f64 / wall.max(1e-9),
            horizon: cfg.horizon,
            partial: t.partial(),
            partial_rule: cfg.partial.to_string(),
            seed: cfg.seed,
            skipped_minibatches: t.state().skipped,
            dropped_events,
            init_from: t.run_config().init_from.clone(),
            fresh_games: (t.state().fresh_games.resumes > 0).then_some(t.state().fresh_games),
            build: Some(env!("PGAE_BUILD").to_string()),
        };
        write_atomic(
            &self.summary(),
            serde_json::to_string_pretty(&s)?.as_bytes(),
        )
        .context("writing summary.json")
    }

    pub fn write_error(&self, msg: &str) {
        let _ = write_atomic(&self.error(), msg.as_bytes());
    }
}

/// What a resume over fresh games says (microRTS).
/// A run's config.toml: the PPO fields, and above them, as comments (so the file still reads
/// back as `--config`), what they do not hold: the env id, its `--env-arg`s and the run the
/// policy started from.
pub fn config_toml(
    env: &str,
    env_args: &pgae::env::EnvArgs,
    init_from: Option<&std::path::Path>,
    cfg: &pgae::ppo::PpoConfig,
) -> Result<String> {
    let mut s = format!("# env = {env:?}\n");
    for (k, v) in env_args {
        s += &format!("# --env-arg {k}={v}\n");
    }
    if let Some(from) = init_from {
        s += &format!("# --init-from {}\n", from.display());
    }
    Ok(s + &toml::to_string(cfg)?)
}

pub fn fresh_games_note(f: pgae::trainer::FreshGames) -> String {
    format!(
        "resumed with fresh games (the microRTS engine cannot restore a game): dropped {} \
         episodes in progress and {} carried samples not yet trained on (summary.json: fresh_games)",
        f.dropped_episodes, f.dropped_steps
    )
}

/// The checkpoint a path names: a run folder's `checkpoint.pgae`, or the file itself.
pub fn checkpoint_of(path: &std::path::Path) -> PathBuf {
    if path.is_dir() {
        RunDir::new(path).checkpoint()
    } else {
        path.to_path_buf()
    }
}

/// Loads the trained policy of `from` (a run folder or a checkpoint file) into the new run
/// `t` ([`Trainer::warm_start`]).
pub fn warm_start(t: &mut Trainer, from: &std::path::Path) -> Result<()> {
    let file = checkpoint_of(from);
    let bytes = std::fs::read(&file).with_context(|| {
        format!(
            "--init-from {}: cannot read {}; name a finished run's folder (it holds {}) or its \
             checkpoint file",
            from.display(),
            file.display(),
            pgae::experiments::CHECKPOINT_FILE
        )
    })?;
    t.warm_start(&bytes, &from.display().to_string())
        .with_context(|| format!("--init-from {}", from.display()))?;
    let i = t
        .run_config()
        .init_from
        .as_ref()
        .expect("set by warm_start");
    outln!(
        "starting from the policy of {} ({} after {} steps)",
        i.source,
        i.env_id,
        i.global_step
    );
    Ok(())
}

/// `runs/<env>-<seed>-<unix time>`.
pub fn default_path(env: &str, seed: u64) -> PathBuf {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("runs/{env}-{seed}-{now}"))
}
