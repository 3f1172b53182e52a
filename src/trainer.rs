//! The training loop as a state machine that its caller steps: natively a background thread
//! calls [`Trainer::step_for`] in a loop, in the browser the frame loop calls it with a few
//! milliseconds per frame. Commands go in through a [`CommandSender`] and take effect at the
//! next rollout boundary; events come out through a bounded [`EventQueue`] that drops the
//! oldest event (and counts it) rather than ever blocking training.
//!
//! One iteration of Algorithm 1:
//! 1. collect: step the envs whose window is not full until every env has T steps;
//! 2. estimate: recompute V for every sample with the current critic, truncated GAE per window
//!    (`gae.rs`), and the number of used steps per env: max(ε, last episode end + 1);
//! 3. update: K epochs of shuffled minibatches over the used samples;
//! 4. carry: drop each env's used steps from its window; the rest start the next window.

use crate::env::{EnvError, EnvSnapshot, Parallelism, Space, VecEnv};
use crate::gae::{self, GaeError, Steps};
use crate::ppo::loss::LossCoefs;
use crate::ppo::model::{ActionKind, LayerNoise};
use crate::ppo::normalize::{ObsNormalizer, RewardNormalizer};
use crate::ppo::{Agent, DeviceKind, PpoConfig, RolloutBuffer, StepStats, TrainBatch};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use web_time::Instant;

/// What a run trains: the environment and the hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub env_id: String,
    pub ppo: PpoConfig,
    pub device: DeviceKind,
    #[serde(skip)]
    pub threads: bool,
}

impl RunConfig {
    pub fn new(env_id: &str, ppo: PpoConfig) -> Self {
        Self {
            env_id: env_id.to_string(),
            ppo,
            device: DeviceKind::Flex,
            threads: false,
        }
    }
}

/// Requests to a running trainer. All take effect at the next rollout boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Set T and ε together (1 ≤ ε ≤ T). Carried samples beyond the new T are dropped.
    SetWindow {
        horizon: usize,
        partial: usize,
    },
    SetHorizon(usize),
    SetPartial(usize),
    SetGamma(f32),
    SetLambda(f32),
    SetLearningRate(f32),
    SetClipCoef(f32),
    SetEntCoef(f32),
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
    pub partial: usize,
    pub gamma: f32,
    pub lambda: f32,
    pub bootstrap: gae::Bootstrap,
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
    pub partial: usize,
    pub used_samples: usize,
    pub carried_samples: usize,
    pub skipped_minibatches: u64,
    pub env_s: f64,
    pub inference_s: f64,
    pub gae_s: f64,
    pub update_s: f64,
}

/// A finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEvent {
    pub env: usize,
    pub episode_return: f64,
    pub length: usize,
    pub global_step: u64,
    pub truncated: bool,
}

/// What the trainer reports.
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
    /// The state of env 0 for drawing, every [`Trainer::render_every`] steps.
    Frame {
        global_step: u64,
        state: crate::env::RenderState,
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
    fn push(&self, e: Event) {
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
    fn take(&self) -> Vec<(u64, Command)> {
        self.0
            .lock()
            .map(|mut g| g.1.drain(..).collect())
            .unwrap_or_default()
    }
}

/// Why training stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("{0} (the environment returned a non-finite number)")]
    NonFinite(GaeError),
    #[error(
        "{0} updates in a row had a non-finite loss or gradient; stopped (lower the learning rate, or enable --norm-reward / --norm-obs)"
    )]
    Diverged(u32),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

/// Progress of [`Trainer::step_for`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Running,
    Paused,
    Finished,
}

/// Seconds spent in each part of training.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub env_s: f64,
    pub inference_s: f64,
    pub gae_s: f64,
    pub update_s: f64,
}

struct UpdateState {
    batch: TrainBatch,
    used: Vec<usize>,
    epoch: usize,
    next: usize,
    perm: Vec<usize>,
    sums: StepStats,
    steps: usize,
    explained_variance: f32,
    lr: f32,
}

enum Phase {
    Collect,
    Update(Box<UpdateState>),
    Finished,
}

/// Everything that is saved in a checkpoint besides the networks.
#[derive(Serialize, Deserialize)]
struct SavedState {
    version: u32,
    run: RunConfig,
    cfg: PpoConfig,
    iteration: u64,
    global_step: u64,
    episodes: u64,
    returns: VecDeque<f64>,
    ep_return: Vec<f64>,
    ep_len: Vec<usize>,
    rng: ChaCha8Rng,
    obs: Vec<f32>,
    obs_norm: ObsNormalizer,
    rew_norm: RewardNormalizer,
    buffer: RolloutBuffer,
    envs: Vec<EnvSnapshot>,
    history: Vec<IterationMetrics>,
    wall_s: f64,
    noise: Vec<LayerNoise>,
    skipped: u64,
    timings: Timings,
}

const CHECKPOINT_MAGIC: &[u8; 8] = b"PGAECKPT";
const CHECKPOINT_VERSION: u32 = 1;

pub struct Trainer {
    run: RunConfig,
    cfg: PpoConfig,
    envs: VecEnv,
    agent: Agent,
    buffer: RolloutBuffer,
    obs_norm: ObsNormalizer,
    rew_norm: RewardNormalizer,
    rng: ChaCha8Rng,
    /// The current (normalized) observation of every env.
    obs: Vec<f32>,
    phase: Phase,
    paused: bool,
    pause_after_iteration: bool,
    iteration: u64,
    global_step: u64,
    episodes: u64,
    returns: VecDeque<f64>,
    ep_return: Vec<f64>,
    ep_len: Vec<usize>,
    nan_streak: u32,
    skipped: u64,
    history: Vec<IterationMetrics>,
    timings: Timings,
    wall_before: f64,
    started: Instant,
    commands: CommandSender,
    events: EventQueue,
    /// Where `Save` and Ctrl-C write (native CLI).
    pub checkpoint_path: Option<std::path::PathBuf>,
    failure: Option<TrainError>,
    /// True at a rollout boundary: after an update (or at the start), before new steps.
    boundary: bool,
    /// Emit an [`Event::Frame`] of env 0 every this many of its steps (0: never).
    pub render_every: u64,
    env0_steps: u64,
}

fn action_kind(space: &Space) -> ActionKind {
    match space {
        Space::Discrete(n) => ActionKind::Discrete(*n),
        Space::Box { low, .. } => ActionKind::Continuous(low.len()),
    }
}

impl Trainer {
    pub fn new(run: RunConfig) -> Result<Self, TrainError> {
        Self::with_queues(run, CommandSender::default(), EventQueue::new(4096))
    }

    /// A trainer that reads commands from `commands` and writes events into `events`.
    pub fn with_queues(
        run: RunConfig,
        commands: CommandSender,
        events: EventQueue,
    ) -> Result<Self, TrainError> {
        run.ppo.validate().map_err(TrainError::Config)?;
        let par = if run.threads {
            Parallelism::Threads
        } else {
            Parallelism::Sequential
        };
        let envs = VecEnv::make(&run.env_id, run.ppo.num_envs, par)?;
        Self::with_vec_env(run, envs, commands, events)
    }

    /// A trainer over environments built by the caller (any [`crate::env::Env`]); `run.env_id`
    /// is then only a label, and `Reset`/checkpoint loading rebuild from the registry.
    pub fn with_vec_env(
        run: RunConfig,
        mut envs: VecEnv,
        commands: CommandSender,
        events: EventQueue,
    ) -> Result<Self, TrainError> {
        let cfg = run.ppo.clone();
        cfg.validate().map_err(TrainError::Config)?;
        if envs.num_envs() != cfg.num_envs {
            return Err(TrainError::Config(format!(
                "num_envs = {} but {} environments were given",
                cfg.num_envs,
                envs.num_envs()
            )));
        }
        let kind = action_kind(&envs.spec().action_space);
        let obs_dim = envs.obs_dim();
        let agent = Agent::new(
            obs_dim, kind, cfg.hidden, cfg.layers, cfg.noisy, cfg.seed, run.device,
        )
        .map_err(TrainError::Config)?;
        let act_dim = agent.act_dim();
        let mut obs_norm = ObsNormalizer::new(obs_dim, cfg.norm_obs);
        let raw = envs.reset(Some(cfg.seed))?.to_vec();
        obs_norm.update(&raw);
        let mut obs = raw;
        obs_norm.apply(&mut obs);
        let mut t = Self {
            buffer: RolloutBuffer::new(cfg.horizon, cfg.num_envs, obs_dim, act_dim),
            rew_norm: RewardNormalizer::new(cfg.num_envs, cfg.gamma as f64, cfg.norm_reward),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            obs_norm,
            obs,
            envs,
            agent,
            phase: Phase::Collect,
            paused: false,
            pause_after_iteration: false,
            iteration: 0,
            global_step: 0,
            episodes: 0,
            returns: VecDeque::new(),
            ep_return: vec![0.0; cfg.num_envs],
            ep_len: vec![0; cfg.num_envs],
            nan_streak: 0,
            skipped: 0,
            history: vec![],
            timings: Timings::default(),
            wall_before: 0.0,
            started: Instant::now(),
            commands,
            events,
            checkpoint_path: None,
            failure: None,
            boundary: true,
            render_every: 0,
            env0_steps: 0,
            cfg,
            run,
        };
        t.agent.resample_noise(&mut t.rng);
        Ok(t)
    }

    pub fn commands(&self) -> CommandSender {
        self.commands.clone()
    }
    pub fn events(&self) -> EventQueue {
        self.events.clone()
    }
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }
    pub fn run_config(&self) -> &RunConfig {
        &self.run
    }
    pub fn global_step(&self) -> u64 {
        self.global_step
    }
    pub fn iteration(&self) -> u64 {
        self.iteration
    }
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
    pub fn history(&self) -> &[IterationMetrics] {
        &self.history
    }
    pub fn timings(&self) -> Timings {
        self.timings
    }
    pub fn is_paused(&self) -> bool {
        self.paused
    }
    pub fn failure(&self) -> Option<&TrainError> {
        self.failure.as_ref()
    }
    pub fn vec_env(&self) -> &VecEnv {
        &self.envs
    }
    pub fn agent(&self) -> &Agent {
        &self.agent
    }
    pub fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Mean return of the last `n` finished episodes.
    pub fn mean_return_last(&self, n: usize) -> Option<f64> {
        let k = self.returns.len().min(n);
        (k > 0).then(|| self.returns.iter().rev().take(k).sum::<f64>() / k as f64)
    }

    fn emit(&self, e: Event) {
        self.events.push(e);
    }

    /// Runs for about `budget` of wall time (at least one env step or minibatch) and returns
    /// where training stands. Errors stop training for good.
    pub fn step_for(&mut self, budget: Duration) -> Result<Status, TrainError> {
        if let Some(e) = &self.failure {
            return Err(e.clone());
        }
        let r = self.step_inner(budget);
        if let Err(e) = &r {
            self.failure = Some(e.clone());
            self.emit(Event::Failed(e.to_string()));
            self.phase = Phase::Finished;
        }
        r
    }

    fn step_inner(&mut self, budget: Duration) -> Result<Status, TrainError> {
        let start = Instant::now();
        loop {
            match &mut self.phase {
                Phase::Finished => {
                    // Commands still work after the end (Save, Reset, a new window...).
                    self.apply_commands()?;
                    return Ok(if matches!(self.phase, Phase::Finished) {
                        Status::Finished
                    } else {
                        Status::Running
                    });
                }
                Phase::Collect => {
                    if self.at_boundary() {
                        self.apply_commands()?;
                        if matches!(self.phase, Phase::Finished) {
                            continue;
                        }
                        if self.paused {
                            return Ok(Status::Paused);
                        }
                        if self.global_step >= self.cfg.total_steps as u64 {
                            self.phase = Phase::Finished;
                            self.emit(Event::Finished);
                            return Ok(Status::Finished);
                        }
                    }
                    if self.buffer.all_full() {
                        self.begin_update()?;
                    } else {
                        self.collect_step()?;
                    }
                }
                Phase::Update(_) => {
                    if self.update_step()? {
                        self.finish_update();
                    }
                }
            }
            if start.elapsed() >= budget {
                return Ok(Status::Running);
            }
        }
    }

    fn action_for_env(&self, raw: &[f32]) -> Vec<f32> {
        // Continuous actions are clipped to the space's bounds for the env (CleanRL's
        // ClipAction); the buffer keeps the sampled action for the log-prob.
        match &self.envs.spec().action_space {
            Space::Box { low, high } => raw
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let j = i % low.len();
                    a.clamp(low[j], high[j])
                })
                .collect(),
            Space::Discrete(_) => raw.to_vec(),
        }
    }

    /// One step of every env whose window still needs steps.
    fn collect_step(&mut self) -> Result<(), TrainError> {
        self.boundary = false;
        let n = self.cfg.num_envs;
        let d = self.envs.obs_dim();
        let a = self.agent.act_dim();
        let active = self.buffer.needs_steps();
        let t0 = Instant::now();
        let (actions, logprobs) = self.agent.act(&self.obs, &mut self.rng, false);
        let t1 = Instant::now();
        let env_actions = self.action_for_env(&actions);
        let step = self.envs.step(&env_actions, Some(&active))?;
        let mut next_obs = step.obs.to_vec();
        let mut final_obs = step.final_obs.to_vec();
        let reward = step.reward.to_vec();
        let terminated = step.terminated.to_vec();
        let truncated = step.truncated.to_vec();
        let t2 = Instant::now();
        if let Some(i) = (0..n).find(|&i| active[i] && !reward[i].is_finite()) {
            return Err(TrainError::NonFinite(GaeError::NonFinite {
                name: "reward",
                index: i,
                value: reward[i] as f32,
            }));
        }
        let done: Vec<bool> = (0..n).map(|i| terminated[i] || truncated[i]).collect();
        let norm_reward = self.rew_norm.step(&reward, &done, &active);
        // Observation statistics see every new observation of the active envs.
        let mut fresh = Vec::with_capacity(n * d);
        for i in (0..n).filter(|&i| active[i]) {
            fresh.extend_from_slice(&next_obs[i * d..(i + 1) * d]);
        }
        self.obs_norm.update(&fresh);
        self.obs_norm.apply(&mut next_obs);
        self.obs_norm.apply(&mut final_obs);
        for i in 0..n {
            if !active[i] {
                continue;
            }
            self.buffer.push(
                i,
                crate::ppo::buffer::Sample {
                    obs: &self.obs[i * d..(i + 1) * d],
                    action: &actions[i * a..(i + 1) * a],
                    logprob: logprobs[i],
                    reward: norm_reward[i],
                    raw_reward: reward[i],
                    terminated: terminated[i],
                    truncated: truncated[i],
                    final_obs: &final_obs[i * d..(i + 1) * d],
                    step_index: self.global_step,
                },
            );
            self.global_step += 1;
            self.ep_return[i] += reward[i];
            self.ep_len[i] += 1;
            if done[i] {
                self.episodes += 1;
                self.returns.push_back(self.ep_return[i]);
                if self.returns.len() > 100 {
                    self.returns.pop_front();
                }
                self.emit(Event::Episode(EpisodeEvent {
                    env: i,
                    episode_return: self.ep_return[i],
                    length: self.ep_len[i],
                    global_step: self.global_step,
                    truncated: truncated[i] && !terminated[i],
                }));
                self.ep_return[i] = 0.0;
                self.ep_len[i] = 0;
            }
            self.obs[i * d..(i + 1) * d].copy_from_slice(&next_obs[i * d..(i + 1) * d]);
        }
        if active[0] {
            self.env0_steps += 1;
            if self.render_every > 0
                && self.env0_steps.is_multiple_of(self.render_every)
                && let Some(state) = self.envs.envs()[0].render_state()
            {
                self.emit(Event::Frame {
                    global_step: self.global_step,
                    state,
                });
            }
        }
        self.timings.inference_s += (t1 - t0).as_secs_f64();
        self.timings.env_s += (t2 - t1).as_secs_f64();
        Ok(())
    }

    /// Values, GAE and the used/carried split of the full windows; emits the rollout.
    fn begin_update(&mut self) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let (n, horizon) = (self.cfg.num_envs, self.cfg.horizon);
        let d = self.envs.obs_dim();
        let a = self.agent.act_dim();
        let b = &self.buffer;
        // Every sample's value under the current critic (carried ones included).
        let values = self.agent.values(&b.obs);
        let trunc_cells: Vec<usize> = (0..n * horizon).filter(|&c| b.truncated[c]).collect();
        let mut fin = Vec::with_capacity(trunc_cells.len() * d);
        for &c in &trunc_cells {
            fin.extend_from_slice(&b.final_obs[c * d..(c + 1) * d]);
        }
        let fin_values = self.agent.values(&fin);
        let mut final_value = vec![0.0f32; n * horizon];
        for (k, &c) in trunc_cells.iter().enumerate() {
            final_value[c] = fin_values[k];
        }
        let now_values = self.agent.values(&self.obs);
        // Logical, time-major copies of the scalars (observations stay in the ring).
        let len = n * horizon;
        let (mut reward, mut raw_reward, mut value, mut next_value) = (
            vec![0.0; len],
            vec![0.0; len],
            vec![0.0; len],
            vec![0.0; len],
        );
        let (mut term, mut trunc, mut step_index) =
            (vec![false; len], vec![false; len], vec![0u64; len]);
        for e in 0..n {
            for t in 0..horizon {
                let c = b.cell(e, t);
                let k = t * n + e;
                reward[k] = b.reward[c];
                raw_reward[k] = b.raw_reward[c];
                value[k] = values[c];
                term[k] = b.terminated[c];
                trunc[k] = b.truncated[c];
                step_index[k] = b.step_index[c];
                next_value[k] = if b.truncated[c] {
                    final_value[c]
                } else if t + 1 < horizon {
                    values[b.cell(e, t + 1)]
                } else {
                    now_values[e]
                };
            }
        }
        let steps = Steps {
            reward: &reward,
            value: &value,
            next_value: &next_value,
            terminated: &term,
            truncated: &trunc,
        };
        let mut adv = vec![0.0; len];
        gae::truncated_gae_batch_into(&self.cfg.gae_params(), n, &steps, &mut adv)
            .map_err(TrainError::NonFinite)?;
        let used: Vec<usize> = (0..n)
            .map(|e| {
                gae::used_len(
                    (0..horizon).map(|t| term[t * n + e] || trunc[t * n + e]),
                    self.cfg.partial,
                )
            })
            .collect();
        let mut batch = TrainBatch::default();
        for e in 0..n {
            for t in 0..used[e] {
                let c = b.cell(e, t);
                let k = t * n + e;
                batch.obs.extend_from_slice(&b.obs[c * d..(c + 1) * d]);
                batch
                    .actions
                    .extend_from_slice(&b.actions[c * a..(c + 1) * a]);
                batch.old_logprob.push(b.logprob[c]);
                batch.advantages.push(adv[k]);
                batch.returns.push(adv[k] + value[k]);
                batch.old_values.push(value[k]);
            }
        }
        if self.cfg.recompute_logprob {
            batch.old_logprob = self.agent.log_probs(&batch.obs, &batch.actions);
        }
        let explained_variance = explained_variance(&batch.old_values, &batch.returns);
        self.timings.gae_s += t0.elapsed().as_secs_f64();
        self.emit(Event::Rollout(Box::new(RolloutEvent {
            iteration: self.iteration,
            global_step: self.global_step,
            num_envs: n,
            horizon,
            partial: self.cfg.partial,
            gamma: self.cfg.gamma,
            lambda: self.cfg.gae_lambda,
            bootstrap: self.cfg.bootstrap,
            raw_reward,
            reward,
            value,
            next_value,
            terminated: term,
            truncated: trunc,
            advantage: adv,
            used: used.clone(),
            step_index,
        })));
        let frac = if self.cfg.anneal_lr {
            (1.0 - self.global_step as f64 / self.cfg.total_steps as f64).max(0.0) as f32
        } else {
            1.0
        };
        let mut perm: Vec<usize> = (0..batch.len()).collect();
        shuffle(&mut perm, &mut self.rng);
        self.phase = Phase::Update(Box::new(UpdateState {
            batch,
            used,
            epoch: 0,
            next: 0,
            perm,
            sums: StepStats::default(),
            steps: 0,
            explained_variance,
            lr: self.cfg.learning_rate * frac,
        }));
        Ok(())
    }

    /// One minibatch; returns true when the update is complete.
    fn update_step(&mut self) -> Result<bool, TrainError> {
        let t0 = Instant::now();
        let Phase::Update(u) = &mut self.phase else {
            unreachable!()
        };
        let total = u.batch.len();
        let mb = total.div_ceil(self.cfg.num_minibatches).max(1);
        let end = (u.next + mb).min(total);
        let coefs = LossCoefs {
            clip_coef: self.cfg.clip_coef,
            clip_vloss: self.cfg.clip_vloss,
            vf_coef: self.cfg.vf_coef,
            ent_coef: self.cfg.ent_coef,
        };
        let idx = &u.perm[u.next..end];
        match self.agent.train_minibatch(
            &u.batch,
            idx,
            &coefs,
            u.lr,
            self.cfg.max_grad_norm,
            self.cfg.norm_adv,
        ) {
            Some(s) => {
                self.nan_streak = 0;
                u.sums.policy_loss += s.policy_loss;
                u.sums.value_loss += s.value_loss;
                u.sums.entropy += s.entropy;
                u.sums.approx_kl += s.approx_kl;
                u.sums.clip_fraction += s.clip_fraction;
                u.steps += 1;
            }
            None => {
                self.nan_streak += 1;
                self.skipped += 1;
                let msg = format!(
                    "iteration {}: skipped a minibatch update with a non-finite loss or gradient",
                    self.iteration
                );
                tracing::warn!("{msg}");
                self.events.push(Event::Warning(msg));
                if self.nan_streak >= 3 {
                    return Err(TrainError::Diverged(self.nan_streak));
                }
            }
        }
        u.next = end;
        let mut done = false;
        if u.next >= total {
            u.epoch += 1;
            u.next = 0;
            if u.epoch >= self.cfg.update_epochs {
                done = true;
            } else {
                shuffle(&mut u.perm, &mut self.rng);
            }
        }
        self.timings.update_s += t0.elapsed().as_secs_f64();
        Ok(done)
    }

    fn finish_update(&mut self) {
        let Phase::Update(u) = std::mem::replace(&mut self.phase, Phase::Collect) else {
            unreachable!()
        };
        self.agent.sync();
        for (e, &k) in u.used.iter().enumerate() {
            self.buffer.consume(e, k);
        }
        self.agent.resample_noise(&mut self.rng);
        let k = u.steps.max(1) as f32;
        let wall = self.wall_s();
        let m = IterationMetrics {
            iteration: self.iteration,
            global_step: self.global_step,
            wall_s: wall,
            sps: self.global_step as f64 / wall.max(1e-9),
            episodes: self.episodes,
            mean_return_last20: self.mean_return_last(20),
            policy_loss: u.sums.policy_loss / k,
            value_loss: u.sums.value_loss / k,
            entropy: u.sums.entropy / k,
            approx_kl: u.sums.approx_kl / k,
            clip_fraction: u.sums.clip_fraction / k,
            explained_variance: u.explained_variance,
            learning_rate: u.lr,
            horizon: self.cfg.horizon,
            partial: self.cfg.partial,
            used_samples: u.batch.len(),
            carried_samples: self.buffer.carried(),
            skipped_minibatches: self.skipped,
            env_s: self.timings.env_s,
            inference_s: self.timings.inference_s,
            gae_s: self.timings.gae_s,
            update_s: self.timings.update_s,
        };
        self.history.push(m.clone());
        self.emit(Event::Iteration(Box::new(m)));
        self.iteration += 1;
        self.boundary = true;
        if self.pause_after_iteration {
            self.pause_after_iteration = false;
            self.paused = true;
        }
    }

    fn at_boundary(&self) -> bool {
        self.boundary
    }

    /// Validates and applies the queued commands, acknowledging each.
    fn apply_commands(&mut self) -> Result<(), TrainError> {
        for (id, c) in self.commands.take() {
            let result = self.apply(&c);
            self.emit(Event::Ack(Ack {
                id,
                command: c,
                result,
                iteration: self.iteration,
            }));
        }
        Ok(())
    }

    fn apply(&mut self, c: &Command) -> Result<(), String> {
        let mut next = self.cfg.clone();
        match c {
            Command::SetWindow { horizon, partial } => {
                next.horizon = *horizon;
                next.partial = *partial;
            }
            Command::SetHorizon(h) => next.horizon = *h,
            Command::SetPartial(p) => next.partial = *p,
            Command::SetGamma(g) => next.gamma = *g,
            Command::SetLambda(l) => next.gae_lambda = *l,
            Command::SetLearningRate(lr) => next.learning_rate = *lr,
            Command::SetClipCoef(x) => next.clip_coef = *x,
            Command::SetEntCoef(x) => next.ent_coef = *x,
            Command::Pause => {
                self.paused = true;
                return Ok(());
            }
            Command::Resume => {
                self.paused = false;
                self.pause_after_iteration = false;
                return Ok(());
            }
            Command::SingleStep => {
                self.paused = false;
                self.pause_after_iteration = true;
                return Ok(());
            }
            Command::Reset => return self.reset().map_err(|e| e.to_string()),
            Command::Save => return self.save_command(),
        }
        next.validate()?;
        if next.horizon != self.cfg.horizon {
            let (b, dropped) = self.buffer.resized(next.horizon);
            self.buffer = b;
            if dropped > 0 {
                self.emit(Event::Warning(format!(
                    "T changed to {}: {dropped} carried samples did not fit and were dropped",
                    next.horizon
                )));
            }
        }
        if next.gamma != self.cfg.gamma {
            self.rew_norm.gamma = next.gamma as f64;
        }
        self.cfg = next;
        if matches!(self.phase, Phase::Finished) && self.global_step < self.cfg.total_steps as u64 {
            self.phase = Phase::Collect;
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), TrainError> {
        let mut run = self.run.clone();
        run.ppo = self.cfg.clone();
        let fresh = Trainer::with_queues(run, self.commands.clone(), self.events.clone())?;
        let path = self.checkpoint_path.take();
        *self = fresh;
        self.checkpoint_path = path;
        Ok(())
    }

    fn save_command(&mut self) -> Result<(), String> {
        let bytes = self.checkpoint_bytes().map_err(|e| e.to_string())?;
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(p) = self.checkpoint_path.clone() {
            write_atomic(&p, &bytes).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
            self.emit(Event::Checkpoint {
                path: Some(p.display().to_string()),
                bytes: None,
            });
            return Ok(());
        }
        self.emit(Event::Checkpoint {
            path: None,
            bytes: Some(bytes),
        });
        Ok(())
    }

    /// Whether a checkpoint can be taken now (not in the middle of an update).
    pub fn can_checkpoint(&self) -> bool {
        !matches!(self.phase, Phase::Update(_))
    }

    /// Finishes a running update so that a checkpoint can be taken (used before Ctrl-C exits).
    pub fn finish_pending_update(&mut self) -> Result<(), TrainError> {
        while matches!(self.phase, Phase::Update(_)) {
            if self.update_step()? {
                self.finish_update();
            }
        }
        Ok(())
    }

    /// The whole training state as bytes: a header with a checksum, the state as JSON, the
    /// model and the optimizer as burnpack.
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>, TrainError> {
        if !self.can_checkpoint() {
            return Err(TrainError::Checkpoint(
                "cannot checkpoint in the middle of an update".into(),
            ));
        }
        let state = SavedState {
            version: CHECKPOINT_VERSION,
            run: self.run.clone(),
            cfg: self.cfg.clone(),
            iteration: self.iteration,
            global_step: self.global_step,
            episodes: self.episodes,
            returns: self.returns.clone(),
            ep_return: self.ep_return.clone(),
            ep_len: self.ep_len.clone(),
            rng: self.rng.clone(),
            obs: self.obs.clone(),
            obs_norm: self.obs_norm.clone(),
            rew_norm: self.rew_norm.clone(),
            buffer: self.buffer.clone(),
            envs: self.envs.envs().iter().map(|e| e.snapshot()).collect(),
            history: self.history.clone(),
            wall_s: self.wall_s(),
            noise: self.agent.noise.clone(),
            skipped: self.skipped,
            timings: self.timings,
        };
        let json = serde_json::to_vec(&state).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
        let (model, optim) = self.agent.to_bytes().map_err(TrainError::Checkpoint)?;
        let mut body = Vec::with_capacity(json.len() + model.len() + optim.len() + 24);
        for part in [&json, &model, &optim] {
            body.extend_from_slice(&(part.len() as u64).to_le_bytes());
            body.extend_from_slice(part);
        }
        let mut out = Vec::with_capacity(body.len() + 20);
        out.extend_from_slice(CHECKPOINT_MAGIC);
        out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
        out.extend_from_slice(&fnv1a(&body).to_le_bytes());
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Rebuilds a trainer from [`Trainer::checkpoint_bytes`]. A truncated, corrupted or
    /// foreign file is an error that says so.
    pub fn from_checkpoint(
        bytes: &[u8],
        commands: CommandSender,
        events: EventQueue,
    ) -> Result<Self, TrainError> {
        let bad = |m: &str| TrainError::Checkpoint(m.to_string());
        if bytes.len() < 20 || &bytes[..8] != CHECKPOINT_MAGIC {
            return Err(bad("not a pgae checkpoint (wrong magic bytes)"));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != CHECKPOINT_VERSION {
            return Err(TrainError::Checkpoint(format!(
                "checkpoint format version {version}, this pgae reads version {CHECKPOINT_VERSION}"
            )));
        }
        let sum = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        let body = &bytes[20..];
        if fnv1a(body) != sum {
            return Err(bad(
                "checksum mismatch: the file is truncated or corrupted; use an earlier checkpoint or start a new run",
            ));
        }
        let mut parts = Vec::new();
        let mut at = 0usize;
        for _ in 0..3 {
            let len = body.get(at..at + 8).ok_or_else(|| bad("truncated"))?;
            let len = u64::from_le_bytes(len.try_into().unwrap()) as usize;
            at += 8;
            parts.push(body.get(at..at + len).ok_or_else(|| bad("truncated"))?);
            at += len;
        }
        let state: SavedState = serde_json::from_slice(parts[0])
            .map_err(|e| TrainError::Checkpoint(format!("state: {e}")))?;
        let mut run = state.run.clone();
        run.ppo = state.cfg.clone();
        let mut t = Trainer::with_queues(run, commands, events)?;
        if state.buffer.obs_dim != t.buffer.obs_dim
            || state.buffer.num_envs != t.buffer.num_envs
            || state.envs.len() != t.cfg.num_envs
        {
            return Err(bad("the saved buffer does not fit the environment"));
        }
        t.agent
            .load_bytes(parts[1], parts[2])
            .map_err(TrainError::Checkpoint)?;
        for (env, snap) in t.envs.envs_mut().iter_mut().zip(&state.envs) {
            env.restore(snap)?;
        }
        t.iteration = state.iteration;
        t.global_step = state.global_step;
        t.episodes = state.episodes;
        t.returns = state.returns;
        t.ep_return = state.ep_return;
        t.ep_len = state.ep_len;
        t.rng = state.rng;
        t.obs = state.obs;
        t.obs_norm = state.obs_norm;
        t.rew_norm = state.rew_norm;
        t.buffer = state.buffer;
        t.history = state.history;
        t.wall_before = state.wall_s;
        t.started = Instant::now();
        t.agent.noise = state.noise;
        t.skipped = state.skipped;
        t.timings = state.timings;
        t.boundary = t.buffer.len.iter().all(|&l| l < t.buffer.horizon);
        Ok(t)
    }

    /// Runs the deterministic policy (argmax / mean action, observation statistics frozen)
    /// for `episodes` episodes on a fresh copy of the environment seeded with `seed`, `seed+1`, …
    /// Returns (return, length) per episode.
    pub fn evaluate(&self, episodes: usize, seed: u64) -> Result<Vec<(f64, usize)>, TrainError> {
        let mut env = crate::env::make(&self.run.env_id)?;
        let d = self.envs.obs_dim();
        let mut raw = vec![0.0f32; d];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(episodes);
        for k in 0..episodes {
            env.reset(Some(seed + k as u64), &mut raw)?;
            let (mut ret, mut len) = (0.0, 0);
            loop {
                let mut obs = raw.clone();
                self.obs_norm.apply(&mut obs);
                let (action, _) = self.agent.act(&obs, &mut rng, true);
                let action = self.action_for_env(&action);
                let a = match self.envs.spec().action_space {
                    Space::Discrete(_) => crate::env::Action::Discrete(action[0] as usize),
                    Space::Box { .. } => crate::env::Action::Continuous(&action),
                };
                let tr = env.step(a, &mut raw)?;
                ret += tr.reward;
                len += 1;
                if tr.done() {
                    break;
                }
            }
            out.push((ret, len));
        }
        Ok(out)
    }

    /// Sets the total step budget (e.g. to continue a finished run for longer).
    pub fn set_total_steps(&mut self, total: usize) {
        self.cfg.total_steps = total;
        if matches!(self.phase, Phase::Finished)
            && self.global_step < total as u64
            && self.failure.is_none()
        {
            self.phase = Phase::Collect;
        }
    }
}

fn explained_variance(pred: &[f32], target: &[f32]) -> f32 {
    let n = target.len() as f64;
    if n < 2.0 {
        return f32::NAN;
    }
    let var = |xs: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = xs.collect();
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let vy = var(&mut target.iter().map(|x| *x as f64));
    let vr = var(&mut target.iter().zip(pred).map(|(y, p)| (*y - *p) as f64));
    if vy == 0.0 {
        f32::NAN
    } else {
        (1.0 - vr / vy) as f32
    }
}

fn shuffle(v: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

fn fnv1a(data: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in data {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Writes `bytes` to `path` through a temporary file and a rename, so that a crash never
/// leaves a half-written file under `path`.
#[cfg(not(target_arch = "wasm32"))]
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = path.with_extension("tmp");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
