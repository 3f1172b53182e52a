//! What flows between the trainer and everything that watches or steers it: commands in,
//! acknowledgements and events out, the bounded queues that carry them, and the small
//! [`EventSink`] interface the run's outputs implement (the Rerun logger, the metrics CSV
//! writer, the CLI's progress line), fanned out by [`FanOut`]. The app folds events into its
//! own plot state.
//!
//! Nothing here depends on the trainer, so telemetry depends on this module only.

use crate::env::RenderState;
use crate::gae::{AutoChoice, BiasSample, BiasSummary, Bootstrap};
use crate::ppo::PpoOverrides;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// Requests to a running trainer. All take effect at the next rollout boundary.
// A few commands per session: their size does not matter, the plain `Set(overrides)` does.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Change hyperparameters: the fields that are set, applied as a config file or a flag
    /// is ([`crate::ppo::PpoConfig::with`]: ε follows T, `partial = "T"` is T), validated
    /// together. A new T drops the carried samples beyond it. Fields the run is built from
    /// (`num_envs`, `hidden`, `layers`, `noisy`, `norm_obs`, `norm_reward`, `seed`) are
    /// refused: they need a new run.
    Set(PpoOverrides),
    Pause,
    Resume,
    /// Run one iteration, then pause.
    SingleStep,
    /// Start over from fresh networks and environments with the current settings.
    Reset,
    /// Write a checkpoint (natively, to the run's checkpoint path).
    Save,
}

/// The trainer's answer to a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ack {
    pub id: u64,
    pub command: Command,
    /// `Err(reason)` if the command was refused; nothing changed then.
    pub result: Result<(), String>,
    /// The iteration from which the change is in effect.
    pub iteration: u64,
}

/// One rollout as the update saw it, time-major (`[t][env]`) in each env's window order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutEvent {
    pub iteration: u64,
    pub global_step: u64,
    pub num_envs: usize,
    pub horizon: usize,
    /// ε of this window.
    pub partial: usize,
    pub gamma: f32,
    #[serde(alias = "lambda")]
    pub gae_lambda: f32,
    pub bootstrap: Bootstrap,
    /// The environment's reward (before normalization).
    pub raw_reward: Vec<f64>,
    /// The reward the update trained with (normalized if enabled).
    pub reward: Vec<f32>,
    pub value: Vec<f32>,
    pub next_value: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// Â^T of every step of the window.
    pub advantage: Vec<f32>,
    /// Used steps per env (the rest were carried).
    pub used: Vec<usize>,
    /// Global step index at which each sample was collected.
    pub step_index: Vec<u64>,
    /// B_t of env 0's steps whose episodes this rollout completed (the run's bias tracker).
    pub env0_bias: Vec<BiasSample>,
}

/// Numbers of one iteration (a row of `metrics.csv`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationMetrics {
    pub iteration: u64,
    pub global_step: u64,
    pub wall_s: f64,
    pub sps: f64,
    pub episodes: u64,
    pub mean_return_last20: Option<f64>,
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    pub approx_kl: f32,
    pub clip_fraction: f32,
    pub explained_variance: f32,
    pub learning_rate: f32,
    pub horizon: usize,
    /// ε of this iteration's window.
    pub partial: usize,
    /// ε of the next window (differs under `--partial auto`).
    pub next_partial: usize,
    /// `auto`: the accepted |B_t| (τ · std of the used advantages); empty otherwise.
    pub auto_threshold: Option<f64>,
    /// Std of the advantages the update trained on.
    pub adv_std: f64,
    /// Bias samples (used steps whose episode ended) measured in this iteration.
    pub bias_samples: usize,
    /// Their mean |B_t|.
    pub bias_mean_abs: f64,
    /// The decay of |B_t| towards the window start fitted over recent windows (Eq. 19: γλ).
    pub bias_fitted_decay: Option<f64>,
    pub used_samples: usize,
    pub carried_samples: usize,
    pub skipped_minibatches: u64,
    pub env_s: f64,
    pub inference_s: f64,
    pub gae_s: f64,
    pub update_s: f64,
    /// Games won among the last 100 finished (ties and losses count as not won; the
    /// paper's microRTS score); empty for envs without a `win_loss` reward term.
    #[serde(default)]
    pub win_rate_last100: Option<f64>,
    /// Share of this iteration's windows (one per env) that trained on exactly ε < T steps:
    /// no episode ended after position ε, so ε, not an episode end, set the used length
    /// (empty when ε = T). Where it is near 0, partial GAE is plain PPO whatever ε says.
    #[serde(default)]
    pub partial_bound_share: Option<f64>,
    /// The bias measured up to this iteration (not a `metrics.csv` column).
    #[serde(skip)]
    pub bias: BiasReport,
}

/// A finished episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEvent {
    pub env: usize,
    pub episode_return: f64,
    pub length: usize,
    pub global_step: u64,
    pub truncated: bool,
    /// The episode's sum of each raw reward term, by name (`Env::reward_terms`; empty for
    /// envs whose reward is one number).
    #[serde(default)]
    pub reward_terms: Vec<(String, f64)>,
    /// Won, lost or tied, for envs with a `win_loss` reward term (a game cut by its time
    /// limit is a tie, as gym-microrts counts it).
    #[serde(default)]
    pub outcome: Option<Outcome>,
}

/// How a game ended for the agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Win,
    Tie,
    Loss,
}

impl Outcome {
    /// From a game's summed `win_loss` term (+1 win, −1 loss, 0 neither).
    pub fn from_win_loss(x: f64) -> Self {
        if x > 0.0 {
            Outcome::Win
        } else if x < 0.0 {
            Outcome::Loss
        } else {
            Outcome::Tie
        }
    }
}

/// What the trainer reports.
// `Ack` carries its command (see Command); acks are as rare as commands.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Event {
    Ack(Ack),
    Rollout(Box<RolloutEvent>),
    Iteration(Box<IterationMetrics>),
    Episode(EpisodeEvent),
    /// The command `Save` wrote a checkpoint here (native) or produced these bytes (web).
    Checkpoint {
        path: Option<String>,
        bytes: Option<Vec<u8>>,
    },
    /// The state of env 0 for drawing, every `render_every` steps.
    Frame {
        global_step: u64,
        state: RenderState,
    },
    /// Something went wrong but training goes on (a skipped update, say).
    Warning(String),
    /// Training stopped with an error.
    Failed(String),
    Finished,
}

/// A bounded queue that drops the oldest entry when full and counts the drops.
#[derive(Debug)]
pub struct BoundedQueue<T> {
    items: VecDeque<T>,
    capacity: usize,
    dropped: u64,
}

impl<T> BoundedQueue<T> {
    pub fn new(capacity: usize) -> Self {
        Self {
            items: VecDeque::new(),
            capacity: capacity.max(1),
            dropped: 0,
        }
    }
    pub fn push(&mut self, x: T) {
        if self.items.len() == self.capacity {
            self.items.pop_front();
            self.dropped += 1;
        }
        self.items.push_back(x);
    }
}

/// The consumer side of the trainer's events; clone it to share.
#[derive(Debug, Clone)]
pub struct EventQueue(Arc<Mutex<BoundedQueue<Event>>>);

impl EventQueue {
    pub fn new(capacity: usize) -> Self {
        Self(Arc::new(Mutex::new(BoundedQueue::new(capacity))))
    }
    pub fn push(&self, e: Event) {
        if let Ok(mut q) = self.0.lock() {
            q.push(e);
        }
    }
    /// Takes every queued event.
    pub fn drain(&self) -> Vec<Event> {
        self.0
            .lock()
            .map(|mut q| q.items.drain(..).collect())
            .unwrap_or_default()
    }
    /// Events dropped because nobody drained the queue in time.
    pub fn dropped(&self) -> u64 {
        self.0.lock().map(|q| q.dropped).unwrap_or(0)
    }
}

/// The producer side of commands; clone it to share (a UI thread, a signal handler).
#[derive(Debug, Clone, Default)]
pub struct CommandSender(Arc<Mutex<CommandQueue>>);

/// The last id handed out and the queued (id, command) pairs.
type CommandQueue = (u64, VecDeque<(u64, Command)>);

impl CommandSender {
    /// Queues a command and returns its id (the id its [`Ack`] will carry).
    pub fn send(&self, c: Command) -> u64 {
        let mut g = self.0.lock().expect("command queue");
        g.0 += 1;
        let id = g.0;
        g.1.push_back((id, c));
        id
    }
    /// Takes the queued commands (the trainer's side).
    pub fn take(&self) -> Vec<(u64, Command)> {
        self.0
            .lock()
            .map(|mut g| g.1.drain(..).collect())
            .unwrap_or_default()
    }
}

/// The bias measured by the run's tracker, published with every iteration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BiasReport {
    /// Samples of episodes that ended in this iteration's rollout (windows of this T).
    pub latest: BiasSummary,
    /// The same over the last `recent_rollouts` rollouts of this T (what the app shows and
    /// what `--partial auto` reads).
    pub recent: BiasSummary,
    pub recent_rollouts: usize,
    /// Episodes left out (longer than the tracker's cap, or cut by a resized window).
    pub dropped_episodes: u64,
    /// `auto`: what the rule saw and chose after this update.
    pub auto: Option<AutoChoice>,
}

/// Anything that consumes events: the Rerun logger, the app's live state, the metrics CSV
/// writer, a progress line. A sink never stops training: it keeps its own errors and reports
/// them from [`EventSink::flush`].
pub trait EventSink {
    fn log(&mut self, e: &Event);
    /// Writes out what is buffered; `Err` names what failed.
    fn flush(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// Whether this sink keeps the run's record (metrics.csv): a checkpoint must not be
    /// written past rows it failed to write, or a resume would leave a gap in the record.
    fn keeps_record(&self) -> bool {
        false
    }
}

/// Several sinks, each event to each in order.
#[derive(Default)]
pub struct FanOut {
    sinks: Vec<Box<dyn EventSink>>,
}

impl FanOut {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn with(mut self, s: impl EventSink + 'static) -> Self {
        self.sinks.push(Box::new(s));
        self
    }
    pub fn push(&mut self, s: Box<dyn EventSink>) {
        self.sinks.push(s);
    }
    pub fn len(&self) -> usize {
        self.sinks.len()
    }
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }
    /// Logs every queued event of `q` into every sink.
    pub fn drain(&mut self, q: &EventQueue) {
        for e in q.drain() {
            self.log(&e);
        }
    }
    /// Flushes every sink, as [`EventSink::flush`], with the errors split: those of the sinks
    /// that keep the run's record ([`EventSink::keeps_record`]) first, the others second.
    pub fn flush_split(&mut self) -> (Result<(), String>, Vec<String>) {
        let (mut record, mut other) = (vec![], vec![]);
        for s in &mut self.sinks {
            if let Err(e) = s.flush() {
                if s.keeps_record() {
                    record.push(e);
                } else {
                    other.push(e);
                }
            }
        }
        let record = if record.is_empty() {
            Ok(())
        } else {
            Err(record.join("; "))
        };
        (record, other)
    }
}

impl EventSink for FanOut {
    fn log(&mut self, e: &Event) {
        for s in &mut self.sinks {
            s.log(e);
        }
    }
    /// Flushes every sink (all of them, even after a failure) and joins their errors.
    fn flush(&mut self) -> Result<(), String> {
        let errs: Vec<String> = self
            .sinks
            .iter_mut()
            .filter_map(|s| s.flush().err())
            .collect();
        if errs.is_empty() {
            Ok(())
        } else {
            Err(errs.join("; "))
        }
    }
    fn keeps_record(&self) -> bool {
        self.sinks.iter().any(|s| s.keeps_record())
    }
}
