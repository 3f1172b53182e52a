//! What a run folder's files hold, read back: `summary.json`, `eval.json`, `eval-vs.json`.

use super::{EVAL_VS_FILE, SUMMARY_FILE};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub env: String,
    /// Steps trained so far.
    pub total_steps: u64,
    /// The run's step budget (`total_steps` of its configuration).
    #[serde(default)]
    pub target_steps: u64,
    /// The budget was reached: its steps, or its CPU seconds (a finished run; an
    /// interrupted one is `false`).
    #[serde(default)]
    pub complete: bool,
    pub episodes: u64,
    pub iterations: u64,
    pub mean_return_last20: Option<f64>,
    pub best_mean_return_last20: Option<f64>,
    pub wall_s: f64,
    /// CPU seconds used, all threads, over every session of the run.
    #[serde(default)]
    pub cpu_s: f64,
    /// The run's CPU budget (`cpu_budget_s`), when it has one: it ends at the first iteration
    /// that reaches it, whichever of the two budgets comes first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_budget_s: Option<f64>,
    pub sps: f64,
    pub horizon: usize,
    /// ε of the last window.
    pub partial: usize,
    /// The ε rule (`256` or `auto`).
    #[serde(default)]
    pub partial_rule: String,
    pub seed: u64,
    pub skipped_minibatches: u64,
    pub dropped_events: u64,
    /// The trained policy the run started from (`--init-from`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<crate::trainer::InitFrom>,
    /// Resumes over fresh games (microRTS) and the episodes in progress they dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fresh_games: Option<crate::trainer::FreshGames>,
    /// The commit of the pgae that wrote this summary (`git describe`: the commit its
    /// checkout sat on); absent in runs written before 2026-12-23.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub build: Option<String>,
}

impl Summary {
    pub fn read(run: &Path) -> Result<Self, String> {
        let p = run.join(SUMMARY_FILE);
        let text =
            std::fs::read_to_string(&p).map_err(|e| format!("reading {}: {e}", p.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("parsing {}: {e}", p.display()))
    }
}

/// What `pgae eval` writes into the run folder (`eval.json`).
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

/// One row of `pgae eval --vs`'s table: the games against one bot.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VsRow {
    pub opponent: String,
    pub env: String,
    pub games: usize,
    pub wins: usize,
    pub ties: usize,
    pub losses: usize,
    pub win_rate: f64,
    pub mean_return: f64,
    pub mean_length: f64,
}

/// What `pgae eval --vs` writes into the run folder (`eval-vs.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VsRecord {
    pub run_env: String,
    pub global_step: u64,
    pub seed: u64,
    pub rows: Vec<VsRow>,
}

impl VsRecord {
    /// The record in run folder `run`, if it has one that parses.
    pub fn read(run: &Path) -> Option<Self> {
        let text = std::fs::read_to_string(run.join(EVAL_VS_FILE)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Games won against the run's own opponent (the rows whose env is the run's env id; a
    /// tie is not a win) and those games; `None` without such games.
    pub fn win_rate(&self) -> Option<(f64, usize)> {
        let own = self.rows.iter().filter(|r| r.env == self.run_env);
        let (games, wins) = own.fold((0, 0), |(g, w), r| (g + r.games, w + r.wins));
        (games > 0).then(|| (wins as f64 / games as f64, games))
    }
}
