//! The training loop as a state machine that its caller steps: natively a background thread
//! calls [`Trainer::step_for`] in a loop, in the browser the frame loop calls it with a few
//! milliseconds per frame. Commands go in through a [`CommandSender`] and take effect at the
//! next rollout boundary; events come out through a bounded [`EventQueue`] that drops the
//! oldest event (and counts it) rather than ever blocking training.
//!
//! One iteration of Algorithm 1, one file each:
//! 1. [`collect`]: step the envs whose window is not full until every env has T steps;
//! 2. [`estimate`]: recompute V for every sample with the current critic, truncated GAE per
//!    window (`gae`), and the number of used steps per env: max(ε, last episode end + 1);
//! 3. [`update`]: K epochs of shuffled minibatches over the used samples;
//! 4. carry: drop each env's used steps from its window; the rest start the next window.
//!
//! Everything a checkpoint holds is one [`TrainState`]; see [`checkpoint`] for what is not.

mod bias;
mod checkpoint;
mod collect;
mod commands;
mod estimate;
mod evaluate;
mod probe;
mod update;

pub use crate::events::{
    Ack, BoundedQueue, Command, CommandSender, EpisodeEvent, Event, EventQueue, IterationMetrics,
    RolloutEvent,
};
pub use bias::{BiasTracker, RECENT_ROLLOUTS, recent_rollouts_for};
#[cfg(not(target_arch = "wasm32"))]
pub use checkpoint::write_atomic;
pub use checkpoint::{CHECKPOINT_VERSION, FreshGames, TrainState};
pub use evaluate::EvalEpisode;
pub use probe::{BiasProbe, PROBE_EPISODE_CAP, ProbeRollout, ProbeSummary};

use crate::env::{EnvError, Parallelism, Space, VecEnv};
use crate::gae::{GaeError, PartialSchedule};
use crate::ppo::model::ActionKind;
use crate::ppo::normalize::{ObsNormalizer, RewardNormalizer};
use crate::ppo::{Agent, DeviceKind, PpoConfig, RolloutBuffer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::time::Duration;
use update::UpdateState;
use web_time::Instant;

/// What a run trains: the environment and the hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub env_id: String,
    pub ppo: PpoConfig,
    pub device: DeviceKind,
    /// Step the environments on a thread pool (results are the same either way).
    #[serde(default)]
    pub threads: bool,
    /// The longest episode (in steps) whose bias is measured.
    #[serde(default = "default_bias_cap")]
    pub bias_episode_cap: usize,
    /// The environment's keyword arguments (`--env-arg KEY=VALUE`; microRTS: opponents,
    /// max_steps, reward_weights).
    #[serde(default, skip_serializing_if = "crate::env::EnvArgs::is_empty")]
    pub env_args: crate::env::EnvArgs,
    /// Where the policy started, when the run began from another run's trained policy
    /// ([`Trainer::warm_start`], `--init-from`) instead of a fresh initialization.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<InitFrom>,
}

/// The trained policy a run started from ([`Trainer::warm_start`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitFrom {
    /// The checkpoint as the caller named it (a run folder or a file).
    pub source: String,
    /// The environment that policy was trained on, and for how many steps.
    pub env_id: String,
    pub global_step: u64,
}

fn default_bias_cap() -> usize {
    100_000
}

impl RunConfig {
    pub fn new(env_id: &str, ppo: PpoConfig) -> Self {
        Self {
            env_id: env_id.to_string(),
            ppo,
            device: DeviceKind::Flex,
            threads: false,
            bias_episode_cap: default_bias_cap(),
            env_args: Default::default(),
            init_from: None,
        }
    }
}

/// CPU seconds this process has used, all threads (`CLOCK_PROCESS_CPUTIME_ID`); where there
/// is no such clock (the page), wall seconds since the first call.
pub fn process_cpu_s() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec into the valid pointer it is given.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    static FIRST: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    FIRST.get_or_init(Instant::now).elapsed().as_secs_f64()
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
        "{0} (the critic's value estimate): the networks diverged; stopped (lower the learning rate, or enable --norm-reward / --norm-obs)"
    )]
    CriticNonFinite(GaeError),
    #[error(
        "{0} updates in a row had a non-finite loss or gradient; stopped (lower the learning rate, or enable --norm-reward / --norm-obs)"
    )]
    Diverged(u32),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

/// Refuses a configuration whose buffer and networks cannot fit this machine's memory, before
/// either is allocated, with the estimate and the fields to lower.
fn check_memory(cfg: &PpoConfig, obs_dim: usize, kind: &ActionKind) -> Result<(), TrainError> {
    let mlp = !matches!(kind, ActionKind::Gridnet { .. });
    let (buffer, nets) = cfg.memory_estimate(obs_dim, kind.act_dim(), kind.mask_dim(), mlp);
    let Some(total) = machine_memory_bytes() else {
        return Ok(());
    };
    let gb = |b: f64| b / 1e9;
    if buffer + nets > 0.9 * total {
        let what = if buffer >= nets {
            format!(
                "num_envs = {} × horizon = {} needs ≈ {:.1} GB for the rollout buffer",
                cfg.num_envs,
                cfg.horizon,
                gb(buffer)
            )
        } else {
            format!(
                "hidden = {} × layers = {} needs ≈ {:.1} GB for the networks and Adam's state",
                cfg.hidden,
                cfg.layers,
                gb(nets)
            )
        };
        return Err(TrainError::Config(format!(
            "{what} ({:.1} GB in all); this machine has {:.1} GB: lower num_envs, horizon or hidden",
            gb(buffer + nets),
            gb(total)
        )));
    }
    Ok(())
}

/// The machine's memory (`/proc/meminfo`'s MemTotal), where it can be read.
fn machine_memory_bytes() -> Option<f64> {
    if cfg!(target_arch = "wasm32") {
        return None;
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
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

enum Phase {
    Collect,
    Update(Box<UpdateState>),
    Finished,
}

pub struct Trainer {
    /// Everything a checkpoint saves (see [`TrainState`]).
    state: TrainState,
    // Beside it, never in the checkpoint's state, by decision:
    /// Saved separately: each env's own snapshot.
    envs: VecEnv,
    /// Saved separately: model and Adam as burnpack, the NoisyLinear noise.
    agent: Agent,
    /// Checkpoints are only taken between updates, so a restored trainer starts collecting.
    phase: Phase,
    /// A UI's pause is the session's, not the run's.
    paused: bool,
    pause_after_iteration: bool,
    /// Queues belong to whoever drives this trainer now.
    commands: CommandSender,
    events: EventQueue,
    /// Where `Save` and Ctrl-C write (native CLI); the caller's choice.
    pub checkpoint_path: Option<std::path::PathBuf>,
    /// A failed run is not checkpointed (the last good checkpoint stays).
    failure: Option<TrainError>,
    /// True at a rollout boundary: after an update (or at the start), before new steps.
    /// Derived from the buffer when restoring.
    boundary: bool,
    /// Wall time of this session (the state holds the time of earlier ones).
    started: Instant,
    /// The process's CPU time when this session of the run began ([`process_cpu_s`]).
    started_cpu: f64,
    /// Emit an [`Event::Frame`] of env 0 every this many of its steps (0: never).
    pub render_every: u64,
    /// Set when this session resumed a run over fresh games (envs that cannot restore their
    /// state): what that dropped, for the caller to say.
    pub resumed_fresh: Option<FreshGames>,
}

fn action_kind(spec: &crate::env::EnvSpec) -> Result<ActionKind, TrainError> {
    let space = &spec.action_space;
    match space {
        Space::Discrete(n) => Ok(ActionKind::Discrete(*n)),
        Space::Box { low, .. } => Ok(ActionKind::Continuous(low.len())),
        Space::MultiDiscrete(nvec) => match spec.grid {
            Some([height, width, _])
                if nvec.len() == height * width * 7
                    && nvec
                        .chunks(7)
                        .all(|c| c == crate::env::microrts_space::ACTION_COMPONENTS) =>
            {
                Ok(ActionKind::Gridnet { height, width })
            }
            _ => Err(TrainError::Config(format!(
                "the action space {space} has no policy here: pgae trains MultiDiscrete actions \
                 only as microRTS grids (7 components per cell of a grid observation)"
            ))),
        },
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
        let envs = VecEnv::make_with(&run.env_id, run.ppo.num_envs, par, &run.env_args)?;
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
        let kind = action_kind(envs.spec())?;
        let obs_dim = envs.obs_dim();
        check_memory(&cfg, obs_dim, &kind)?;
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
        let state = TrainState {
            iteration: 0,
            global_step: 0,
            episodes: 0,
            returns: VecDeque::new(),
            ep_return: vec![0.0; cfg.num_envs],
            ep_len: vec![0; cfg.num_envs],
            ep_terms: vec![0.0; cfg.num_envs * envs.reward_term_names().len()],
            outcomes: VecDeque::new(),
            best_mean_return_last20: None,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            obs,
            obs_norm,
            rew_norm: RewardNormalizer::new(cfg.num_envs, cfg.gamma as f64, cfg.norm_reward),
            buffer: RolloutBuffer::new(cfg.horizon, cfg.num_envs, obs_dim, act_dim)
                .with_masks(agent.mask_dim()),
            partial: partial_schedule(&cfg),
            bias: BiasTracker::new(run.bias_episode_cap),
            wall_s: 0.0,
            cpu_s: 0.0,
            skipped: 0,
            nan_streak: 0,
            env0_steps: 0,
            timings: Timings::default(),
            fresh_games: FreshGames::default(),
            run,
        };
        let mut t = Self {
            state,
            envs,
            agent,
            phase: Phase::Collect,
            paused: false,
            pause_after_iteration: false,
            commands,
            events,
            checkpoint_path: None,
            failure: None,
            boundary: true,
            started: Instant::now(),
            started_cpu: process_cpu_s(),
            render_every: 0,
            resumed_fresh: None,
        };
        t.agent.resample_noise(&mut t.state.rng);
        Ok(t)
    }

    pub fn commands(&self) -> CommandSender {
        self.commands.clone()
    }
    pub fn events(&self) -> EventQueue {
        self.events.clone()
    }
    /// The hyperparameters in effect (live changes included).
    pub fn config(&self) -> &PpoConfig {
        &self.state.run.ppo
    }
    /// Whether the environment reports games (a `win_loss` reward term: microRTS), so
    /// telemetry can show outcomes and win rates.
    pub fn has_games(&self) -> bool {
        crate::env::win_loss_term(self.envs.reward_term_names()).is_some()
    }
    pub fn run_config(&self) -> &RunConfig {
        &self.state.run
    }
    /// Everything a checkpoint saves besides the networks and the environments.
    pub fn state(&self) -> &TrainState {
        &self.state
    }
    /// ε of the next window (the fixed one, or the `auto` rule's current choice).
    pub fn partial(&self) -> usize {
        self.state.partial.partial()
    }
    pub fn global_step(&self) -> u64 {
        self.state.global_step
    }
    pub fn iteration(&self) -> u64 {
        self.state.iteration
    }
    pub fn episodes(&self) -> u64 {
        self.state.episodes
    }
    pub fn timings(&self) -> Timings {
        self.state.timings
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
        self.state.wall_s + self.started.elapsed().as_secs_f64()
    }
    /// CPU seconds the run has used, all threads, over every session ([`process_cpu_s`]).
    pub fn cpu_s(&self) -> f64 {
        self.state.cpu_s + (process_cpu_s() - self.started_cpu).max(0.0)
    }
    /// Whether the run has reached its budget: its total steps, or its CPU seconds when it
    /// has `cpu_budget_s`.
    pub fn budget_reached(&self) -> bool {
        let cfg = self.config();
        self.state.global_step >= cfg.total_steps as u64
            || (cfg.cpu_budget_s > 0.0 && self.cpu_s() >= cfg.cpu_budget_s)
    }
    /// The best mean return of 20 episodes seen at any iteration of the run.
    pub fn best_mean_return_last20(&self) -> Option<f64> {
        self.state.best_mean_return_last20
    }

    /// The bias measured over the recent windows of the current T.
    pub fn bias_recent(&self) -> crate::gae::BiasSummary {
        let c = self.config();
        self.state
            .bias
            .recent_summary(c.horizon, c.gamma as f64 * c.gae_lambda as f64)
    }

    /// Mean return of the last `n` finished episodes.
    pub fn mean_return_last(&self, n: usize) -> Option<f64> {
        let r = &self.state.returns;
        let k = r.len().min(n);
        (k > 0).then(|| r.iter().rev().take(k).sum::<f64>() / k as f64)
    }

    fn emit(&self, e: Event) {
        self.events.push(e);
    }

    /// Runs for about `budget` of wall time (at least one env step or minibatch) and returns
    /// where training stands. Errors stop training for good.
    pub fn step_for(&mut self, budget: Duration) -> Result<Status, TrainError> {
        if self.failure.is_some() {
            self.answer_after_failure();
        }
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
                    if self.boundary {
                        self.apply_commands()?;
                        if matches!(self.phase, Phase::Finished) {
                            continue;
                        }
                        if self.paused {
                            return Ok(Status::Paused);
                        }
                        if self.budget_reached() {
                            self.phase = Phase::Finished;
                            self.emit(Event::Finished);
                            return Ok(Status::Finished);
                        }
                    }
                    if self.state.buffer.all_full() {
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

    /// Sets the budgets (`total_steps`, `cpu_budget_s`: the only fields a running or resumed
    /// run may change this way), through [`PpoConfig::with`] like every other change, e.g. to
    /// continue a finished run for longer. Any other field set is refused.
    pub fn set_budgets(&mut self, budgets: &crate::ppo::PpoOverrides) -> Result<(), TrainError> {
        let only = crate::ppo::PpoOverrides {
            total_steps: budgets.total_steps,
            cpu_budget_s: budgets.cpu_budget_s,
            ..Default::default()
        };
        if *budgets != only {
            return Err(TrainError::Config(
                "only the budgets (total_steps, cpu_budget_s) can be set on a run this way".into(),
            ));
        }
        let cfg = self.state.run.ppo.with(budgets);
        cfg.validate().map_err(TrainError::Config)?;
        self.state.run.ppo = cfg;
        self.continue_if_budget_left();
        Ok(())
    }

    fn continue_if_budget_left(&mut self) {
        if matches!(self.phase, Phase::Finished) && !self.budget_reached() && self.failure.is_none()
        {
            self.phase = Phase::Collect;
        }
    }

    /// Steps the environments on the thread pool (or not) from now on; results are the same.
    pub fn set_threads(&mut self, threads: bool) {
        self.state.run.threads = threads;
        self.envs.set_parallelism(if threads {
            Parallelism::Threads
        } else {
            Parallelism::Sequential
        });
    }
}

/// The ε rule a configuration starts with.
fn partial_schedule(cfg: &PpoConfig) -> PartialSchedule {
    PartialSchedule::new(
        cfg.partial,
        cfg.horizon,
        cfg.auto_tau as f64,
        cfg.auto_min_partial,
    )
}
