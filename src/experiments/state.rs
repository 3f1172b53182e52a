//! Where a run stands (done, running, interrupted, failed, not started), from its folder alone,
//! and the heartbeat that tells a live run from a killed one.

use super::*;

/// Games a "last 100 games" window must hold before its win rate counts as one: before that,
/// the window averages over the whole run so far.
pub const WIN_WINDOW: u64 = 100;

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum RunState {
    Done,
    Failed,
    Running,
    Interrupted,
    Pending,
}

impl RunState {
    pub fn label(self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Failed => "failed",
            RunState::Running => "running",
            RunState::Interrupted => "interrupted",
            RunState::Pending => "pending",
        }
    }
}

/// Whether a `.running` heartbeat was touched in the last 10 minutes.
pub fn heartbeat_fresh(marker: &Path) -> bool {
    std::fs::metadata(marker)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|m| SystemTime::now().duration_since(m).ok())
        .is_some_and(|d| d < Duration::from_secs(600))
}

/// The completion rule shared by both backends (see the module's documentation).
pub fn run_state(run: &Path) -> RunState {
    if Summary::read(run).is_ok_and(|s| s.complete) {
        return RunState::Done;
    }
    if run.join("error.txt").exists() {
        return RunState::Failed;
    }
    if heartbeat_fresh(&run.join(".running")) {
        return RunState::Running;
    }
    if run.join(CHECKPOINT_FILE).exists() {
        RunState::Interrupted
    } else {
        RunState::Pending
    }
}
