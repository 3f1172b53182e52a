//! Environments with Gymnasium semantics.
//!
//! * [`Env`]: `reset(seed)` and `step(action)` returning reward, `terminated` (the MDP ended:
//!   do not bootstrap) and `truncated` (cut by a time limit: bootstrap from the final
//!   observation). Observations are `f32`, written into caller-owned buffers.
//! * [`TimeLimit`]: Gymnasium's wrapper (`truncated` once `max_episode_steps` are taken).
//! * [`VecEnv`]: N copies with same-step auto-reset that keeps each final observation.
//! * [`make`] / [`registry`]: environments by their Gymnasium names.

pub mod classic;
mod geom;
#[cfg(all(feature = "microrts", not(target_arch = "wasm32")))]
pub mod microrts;
pub mod microrts_space;
#[cfg(all(feature = "mujoco", not(target_arch = "wasm32")))]
pub mod mujoco;
pub mod np_random;
mod scene;
mod time_limit;
mod vec_env;
mod ziggurat_tables;

pub use time_limit::TimeLimit;
pub use vec_env::{Parallelism, VecEnv, VecStep};

use serde::{Deserialize, Serialize};

pub use geom::{GeomKind, GeomPose};
pub use scene::{Scene2D, Shape2D};

/// An observation or action space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Space {
    /// `Box(low, high)` of `f32` with one bound per dimension (±∞ allowed).
    Box { low: Vec<f32>, high: Vec<f32> },
    /// `Discrete(n)`: the integers `0..n`.
    Discrete(usize),
    /// `MultiDiscrete(nvec)`: one integer `0..nvec[i]` per component (microRTS: 7 per cell);
    /// valid values may be restricted per step by an action mask.
    MultiDiscrete(Vec<usize>),
}

impl Space {
    /// Number of `f32` values an element of the space takes in a flat buffer (Discrete: 1).
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Box { low, .. } => low.len(),
            Space::Discrete(_) => 1,
            Space::MultiDiscrete(nvec) => nvec.len(),
        }
    }
}

impl std::fmt::Display for Space {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Space::Discrete(n) => write!(f, "Discrete({n})"),
            Space::MultiDiscrete(nvec) if nvec.len() > 16 => {
                write!(
                    f,
                    "MultiDiscrete({:?}… {} components)",
                    &nvec[..7],
                    nvec.len()
                )
            }
            Space::MultiDiscrete(nvec) => write!(f, "MultiDiscrete({nvec:?})"),
            Space::Box { low, high } => {
                let same = |v: &[f32]| v.iter().all(|x| *x == v[0]);
                if !low.is_empty() && same(low) && same(high) {
                    write!(f, "Box({}, {}, ({},))", low[0], high[0], low.len())
                } else {
                    write!(f, "Box({:?}, {:?})", low, high)
                }
            }
        }
    }
}

/// An action: an index for `Discrete`, a vector for `Box`, one whole number (as `f32`, the
/// trainer's action buffer type) per component for `MultiDiscrete`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action<'a> {
    Discrete(usize),
    Continuous(&'a [f32]),
    MultiDiscrete(&'a [f32]),
}

/// What one step returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transition {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

impl Transition {
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Static facts about an environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Gymnasium id, e.g. `CartPole-v1`.
    pub id: String,
    pub observation_space: Space,
    pub action_space: Space,
    /// Seconds of simulated time per step.
    pub dt: f64,
    /// The time limit (`TimeLimit`) that [`make`] applies.
    pub max_episode_steps: Option<usize>,
    /// Gymnasium's `reward_threshold` (the return at which the task counts as solved).
    pub reward_threshold: Option<f64>,
    /// The observation's layout `[height, width, channels]` (channels last) when it is a grid
    /// of cells (microRTS), so a convolutional policy knows its shape; `None`: a flat vector.
    #[serde(default)]
    pub grid: Option<[usize; 3]>,
}

/// What a renderer needs to draw the current state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RenderState {
    /// Cart position (m) and pole angle (rad, 0 = upright); the track is ±`x_limit`.
    CartPole { x: f64, theta: f64, x_limit: f64 },
    /// Pendulum angle (rad, 0 = upright) and the last torque.
    Pendulum { theta: f64, torque: Option<f64> },
    /// Car position on the hill y = 0.45·sin(3x) + 0.55, x in [min, max], goal at `goal`.
    MountainCar {
        position: f64,
        min: f64,
        max: f64,
        goal: f64,
    },
    /// Agent cell on a chain of `len` cells (goal at `len − 1`).
    Chain { position: usize, len: usize },
    /// MuJoCo bodies: every geom's world pose, type and size.
    Bodies(Vec<GeomPose>),
    /// A microRTS board of `width × height` cells, row-major from the top row: per cell
    /// `[owner, kind, hit points, resources]` with owner 0 none, 1 the agent, 2 the
    /// opponent; kind 0 empty, 1 resource, 2 base, 3 barracks, 4 worker, 5 light, 6 heavy,
    /// 7 ranged; hit points and resources as the observation clips them (0–4, 4 = 4 or more).
    Board {
        width: usize,
        height: usize,
        cells: Vec<[u8; 4]>,
    },
}

impl RenderState {
    /// Height of MountainCar's hill at `x` (how Gymnasium draws it: 0.45·sin(3x) + 0.55), for
    /// the drawings of [`RenderState::MountainCar`].
    pub fn mountain_car_height(x: f64) -> f64 {
        0.45 * (3.0 * x).sin() + 0.55
    }

    /// The hill as `n + 1` evenly spaced points `(x, height)` from `min` to `max`.
    pub fn mountain_car_hill(min: f64, max: f64, n: usize) -> impl Iterator<Item = (f64, f64)> {
        (0..=n)
            .map(move |i| min + (max - min) * i as f64 / n as f64)
            .map(|x| (x, Self::mountain_car_height(x)))
    }
}

/// A saved environment state (for checkpoints): physics numbers, step counter, RNG words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    pub state: Vec<f64>,
    pub extra: Vec<i64>,
    pub rng: [u64; 4],
}

/// Errors of environments, all with the reason in words.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    #[error("unknown environment `{0}`; `pgae envs` lists the available ones")]
    Unknown(String),
    #[error("{env}: expected {expected}, got {got}")]
    BadAction {
        env: String,
        expected: String,
        got: String,
    },
    #[error("{env}: action contains a non-finite value ({value}) at index {index}")]
    NonFiniteAction {
        env: String,
        index: usize,
        value: f32,
    },
    #[error("{env}: step() called before reset()")]
    NotReset { env: String },
    #[error("{env}: snapshot does not fit this environment ({reason})")]
    BadSnapshot { env: String, reason: String },
    #[error("{env}: {reason}")]
    Backend { env: String, reason: String },
}

/// An environment with Gymnasium's `reset`/`step` semantics.
pub trait Env: Send {
    fn spec(&self) -> &EnvSpec;

    /// Starts an episode. `Some(seed)` reseeds the environment's generator (Gymnasium's
    /// `reset(seed=...)`); `None` continues its stream. An environment that was never seeded
    /// behaves as if seeded with 0.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError>;

    /// Applies `action`, writes the next observation into `obs`.
    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError>;

    /// The state for drawing.
    fn render_state(&self) -> Option<RenderState> {
        None
    }

    /// Which action values are valid in the current state (after `reset` or `step`), for
    /// masked `MultiDiscrete` spaces (Gymnasium's `info["action_mask"]`): one 0/1 entry per
    /// value of each component, `nvec[0]` entries for component 0, then component 1, and so
    /// on. `None`: every action of the space is valid (all other envs).
    fn action_mask(&self) -> Option<&[i32]> {
        None
    }

    /// The raw terms of the last step's reward, named by [`Env::reward_term_names`] (microRTS:
    /// its 6 reward functions, of which the reward is a weighted sum); `None` for envs whose
    /// reward is one number. A term named `win_loss` is the game's outcome (+1 win, −1 loss).
    fn reward_terms(&self) -> Option<&[f64]> {
        None
    }

    /// The names of [`Env::reward_terms`] (empty: none); [`win_loss_term`] finds the outcome.
    fn reward_term_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// Agents that act in this env at once (self-play microRTS: 2, one per player; every
    /// other env: 1). Each seat is its own slot of a [`VecEnv`], with its own observation,
    /// action, mask, reward terms and episode. An env with several seats is reset with
    /// `obs` holding every seat's observation, one after the other, and stepped with
    /// [`Env::step_seats`]; its [`Env::step`] is refused.
    fn seats(&self) -> usize {
        1
    }

    /// One step of every seat: `actions[s]` is seat s's action, `obs` receives the seats'
    /// next observations, `out` one transition per seat. A one-seat env's is [`Env::step`].
    fn step_seats(
        &mut self,
        actions: &[Action],
        obs: &mut [f32],
        out: &mut Vec<Transition>,
    ) -> Result<(), EnvError> {
        out.clear();
        out.push(self.step(actions[0], obs)?);
        Ok(())
    }

    /// Seat `seat`'s [`Env::action_mask`].
    fn seat_action_mask(&self, seat: usize) -> Option<&[i32]> {
        if seat == 0 { self.action_mask() } else { None }
    }

    /// Seat `seat`'s [`Env::reward_terms`].
    fn seat_reward_terms(&self, seat: usize) -> Option<&[f64]> {
        if seat == 0 { self.reward_terms() } else { None }
    }

    /// Everything needed to continue bit-for-bit after [`Env::restore`].
    fn snapshot(&self) -> EnvSnapshot;

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError>;

    /// Whether [`Env::restore`] can bring back a snapshot. An env that cannot (microRTS: the
    /// Java engine exports no game state) still resumes a run: the trainer starts fresh games
    /// and drops the episodes that were in progress.
    fn restores_state(&self) -> bool {
        true
    }
}

/// Checks an action against a space; the error says what was expected.
pub fn check_action(spec: &EnvSpec, action: &Action) -> Result<(), EnvError> {
    let bad = |got: String| EnvError::BadAction {
        env: spec.id.clone(),
        expected: spec.action_space.to_string(),
        got,
    };
    match (&spec.action_space, action) {
        (Space::Discrete(n), Action::Discrete(a)) => {
            if a >= n {
                return Err(bad(format!("Discrete action {a}")));
            }
        }
        (Space::Box { low, .. }, Action::Continuous(a)) => {
            if a.len() != low.len() {
                return Err(bad(format!("an action of length {}", a.len())));
            }
            if let Some((index, &value)) = a.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(EnvError::NonFiniteAction {
                    env: spec.id.clone(),
                    index,
                    value,
                });
            }
        }
        (Space::MultiDiscrete(nvec), Action::MultiDiscrete(a)) => {
            if a.len() != nvec.len() {
                return Err(bad(format!("an action of {} components", a.len())));
            }
            if let Some((i, x)) = a
                .iter()
                .zip(nvec)
                .enumerate()
                .find(|(_, (x, n))| !(**x >= 0.0 && x.fract() == 0.0 && (**x as usize) < **n))
                .map(|(i, (x, _))| (i, *x))
            {
                return Err(bad(format!("{x} at component {i} (0..{})", nvec[i])));
            }
        }
        (_, Action::Discrete(a)) => return Err(bad(format!("Discrete action {a}"))),
        (_, Action::MultiDiscrete(a)) => {
            return Err(bad(format!(
                "a MultiDiscrete action of {} components",
                a.len()
            )));
        }
        (_, Action::Continuous(a)) => {
            return Err(bad(format!("a continuous action of length {}", a.len())));
        }
    }
    Ok(())
}

/// One registered environment.
pub struct EnvEntry {
    pub id: &'static str,
    pub summary: &'static str,
    /// Builds the raw environment (no time limit).
    pub build: fn() -> Result<Box<dyn Env>, EnvError>,
    /// Whether it needs native code (MuJoCo): not offered in the browser.
    pub native_only: bool,
}

/// Every environment this build knows, in display order.
pub fn registry() -> Vec<EnvEntry> {
    #[allow(unused_mut)]
    let mut all = classic::entries();
    #[cfg(all(feature = "mujoco", not(target_arch = "wasm32")))]
    all.extend(mujoco::entries());
    all
}

/// The environments a UI offers, with a one-line summary: the registry, and in native builds
/// with the `microrts` feature microRTS on 8×8 against three bots (any other id still trains
/// from the command line).
pub fn choices() -> Vec<(String, String)> {
    #[allow(unused_mut)]
    let mut out: Vec<(String, String)> = registry()
        .into_iter()
        .map(|e| (e.id.to_string(), e.summary.to_string()))
        .collect();
    #[cfg(all(feature = "microrts", not(target_arch = "wasm32")))]
    for bot in ["PassiveAI", "RandomBiasedAI", "WorkerRush"] {
        out.push((
            format!("MicroRTS-basesWorkers8x8-vs-{bot}"),
            format!("microRTS 8×8 against {bot} (gridnet policy; needs the engine and a JVM)"),
        ));
    }
    out
}

/// Whether a UI offers `id` ([`choices`]).
pub fn is_choice(id: &str) -> bool {
    choices().iter().any(|(c, _)| c == id)
}

/// Which of `names` ([`Env::reward_term_names`]) is the game's outcome (`win_loss`), if any.
pub fn win_loss_term(names: &[&str]) -> Option<usize> {
    names.iter().position(|n| *n == "win_loss")
}

/// Keyword arguments of an environment, as `gymnasium.make(id, **kwargs)` takes them
/// (`--env-arg KEY=VALUE`). microRTS takes `opponents`, `max_steps` and `reward_weights`
/// ([`microrts::MicroRtsConfig::from_args`]); the other environments take none.
pub type EnvArgs = std::collections::BTreeMap<String, String>;

/// The id of microRTS on `map` against `bot`: `MicroRTS-<map>-vs-<Bot>` (the one place that
/// spells it; known without the `microrts` feature, which checks map and bot).
pub fn microrts_id(map: &str, bot: &str) -> String {
    format!("MicroRTS-{map}-vs-{bot}")
}

/// `MicroRTS-<map>-vs-<Bot>` → (map, bot), unchecked; `None` for any other id.
pub fn split_microrts_id(id: &str) -> Option<(&str, &str)> {
    id.strip_prefix("MicroRTS-")?.rsplit_once("-vs-")
}

/// Parses `KEY=VALUE` (one `--env-arg`).
pub fn parse_env_arg(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
        _ => Err(format!(
            "`{s}`: an environment argument is KEY=VALUE, e.g. max_steps=1000"
        )),
    }
}

/// The environment `id`, wrapped in its time limit, like `gymnasium.make(id)`. microRTS ids
/// (`MicroRTS-<map>-vs-<Bot>`, feature `microrts`) are one game each, cut by the engine at
/// its `max_steps`.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    make_with(id, &EnvArgs::new(), 0)
}

/// [`make`] with keyword arguments, for copy `index` of a vectorized set (an argument may
/// differ per copy: microRTS' opponent mix).
pub fn make_with(id: &str, args: &EnvArgs, index: usize) -> Result<Box<dyn Env>, EnvError> {
    if id.starts_with("MicroRTS-") {
        #[cfg(all(feature = "microrts", not(target_arch = "wasm32")))]
        return Ok(Box::new(microrts::MicroRtsGame::new(
            microrts::MicroRtsConfig::from_args(id, args, index)?,
        )?));
        #[cfg(not(all(feature = "microrts", not(target_arch = "wasm32"))))]
        return Err(EnvError::Backend {
            env: id.to_string(),
            reason: "microRTS needs a native build with the `microrts` feature \
                     (cargo build --release --features microrts; bash scripts/fetch-microrts.sh)"
                .into(),
        });
    }
    let _ = index;
    let entry = registry()
        .into_iter()
        .find(|e| e.id == id)
        .ok_or_else(|| EnvError::Unknown(id.to_string()))?;
    if let Some(k) = args.keys().next() {
        return Err(EnvError::Backend {
            env: id.to_string(),
            reason: format!("unknown argument `{k}`: {id} takes no environment arguments"),
        });
    }
    let env = (entry.build)()?;
    Ok(match env.spec().max_episode_steps {
        Some(limit) => Box::new(TimeLimit::new(env, limit)),
        None => env,
    })
}

pub(crate) fn snapshot_len_check(
    spec: &EnvSpec,
    s: &EnvSnapshot,
    state: usize,
    extra: usize,
) -> Result<(), EnvError> {
    if s.state.len() != state || s.extra.len() != extra {
        return Err(EnvError::BadSnapshot {
            env: spec.id.clone(),
            reason: format!(
                "expected {state} state and {extra} extra values, got {} and {}",
                s.state.len(),
                s.extra.len()
            ),
        });
    }
    Ok(())
}
