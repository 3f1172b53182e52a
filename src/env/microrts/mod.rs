//! microRTS, the paper's second domain, driven through the Java engine gym-microrts uses
//! (feature `microrts`, native only).
//!
//! * The engine: `vendor/microrts` (`bash scripts/fetch-microrts.sh`: `microrts.jar`, the bot
//!   jars and the maps of the PyPI sdist `gym-microrts==0.6.0`), run in one JVM per process,
//!   started on first use from `$JAVA_HOME/lib/server/libjvm.so` (default: Debian's
//!   `openjdk-17-jre-headless`).
//! * [`MicroRtsVecEnv`]: N games against bots through the engine's shared-memory gridnet
//!   client (`tests.JNIGridnetSharedMemVecClient`): observations, masks and actions live in
//!   Rust-owned buffers the JVM reads and writes directly, so a step is two JNI calls plus
//!   one region copy per env for rewards and done flags; no per-cell JNI calls.
//! * Spaces as gym-microrts' `MicroRTSGridModeVecEnv` has them: observation (H, W, 27) one-hot
//!   (hit points 5, resources 5, owner 3, unit type 8, current action 6), action per cell the
//!   7 components [type 6, move 4, harvest 4, return 4, produce direction 4, produce type 7,
//!   attack cell 49] (`MultiDiscrete`), mask per cell of 78 (the components' valid values).
//!   `tests/microrts_parity.rs` checks observations, masks, rewards and done flags against
//!   gym-microrts' own Python env on recorded games.
//! * Rewards: the engine's 6 raw values (win/loss ±1 at the end, resources gathered, workers,
//!   buildings, attacks, combat units produced), kept per step; the scalar reward is their
//!   dot product with the weights (default `[10, 1, 1, 0.2, 1, 4]`, the reference agent's).
//!   A won or lost game is `terminated`; a game cut at `max_steps` is `truncated`. The
//!   engine resets a finished game within the step, so the observation after a done step is
//!   the new game's first (the final one is not available, as in gym-microrts).
//! * Actions outside the mask are dropped by the engine (the unit stays idle), as in
//!   gym-microrts; actions at cells without an own idle unit are ignored. Component values
//!   outside their range are refused ([`EnvError::BadAction`]).

mod jvm;

use super::{Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition};
use jni::objects::{JBooleanArray, JDoubleArray, JIntArray, JObject, JObjectArray, JValue};
use jni::refs::Global;
use jni::{jni_sig, jni_str};
use std::path::{Path, PathBuf};

pub use jvm::{default_root, java_home};

/// One-hot planes of a cell: hit points, resources, owner, unit type (+1, 0 = empty), action.
pub const PLANES: [usize; 5] = [5, 5, 3, 8, 6];
/// Channels of an observation cell (the sum of [`PLANES`]).
pub const OBS_CHANNELS: usize = 27;
/// The components of a cell's action: type, move, harvest, return, produce direction, produce
/// type, attack cell (7 × 7 around the unit).
pub const ACTION_COMPONENTS: [usize; 7] = [6, 4, 4, 4, 4, 7, 49];
/// Mask entries per cell (the sum of [`ACTION_COMPONENTS`]).
pub const MASK_DIM: usize = 78;
/// The engine's reward functions, in the order of the raw reward vector.
pub const REWARD_NAMES: [&str; 6] = [
    "win_loss",
    "resource_gather",
    "produce_worker",
    "produce_building",
    "attack",
    "produce_combat_unit",
];
/// The reference agent's reward weights (gym-microrts' `ppo_gridnet`).
pub const DEFAULT_REWARD_WEIGHTS: [f64; 6] = [10.0, 1.0, 1.0, 0.2, 1.0, 4.0];
/// Game length after which a game is cut (truncated), as in gym-microrts.
pub const DEFAULT_MAX_STEPS: usize = 2000;

/// An opponent of the engine (the bots gym-microrts ships), by the name the CLI takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bot {
    CoacAI,
    Tiamat,
    MixedBot,
    WorkerRush,
    LightRush,
    RandomBiasedAI,
    RandomAI,
    NaiveMCTS,
    PassiveAI,
    Izanagi,
    Droplet,
    Mayari,
    GuidedRojoA3N,
    /// Not a bot: the policy plays both sides of the game (two envs, one per player).
    SelfPlay,
}

impl Bot {
    pub const ALL: [Bot; 13] = [
        Bot::CoacAI,
        Bot::Tiamat,
        Bot::MixedBot,
        Bot::WorkerRush,
        Bot::LightRush,
        Bot::RandomBiasedAI,
        Bot::RandomAI,
        Bot::NaiveMCTS,
        Bot::PassiveAI,
        Bot::Izanagi,
        Bot::Droplet,
        Bot::Mayari,
        Bot::GuidedRojoA3N,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Bot::CoacAI => "CoacAI",
            Bot::Tiamat => "Tiamat",
            Bot::MixedBot => "MixedBot",
            Bot::WorkerRush => "WorkerRush",
            Bot::LightRush => "LightRush",
            Bot::RandomBiasedAI => "RandomBiasedAI",
            Bot::RandomAI => "RandomAI",
            Bot::NaiveMCTS => "NaiveMCTS",
            Bot::PassiveAI => "PassiveAI",
            Bot::Izanagi => "Izanagi",
            Bot::Droplet => "Droplet",
            Bot::Mayari => "Mayari",
            Bot::GuidedRojoA3N => "GuidedRojoA3N",
            Bot::SelfPlay => "SelfPlay",
        }
    }

    /// The Java class (JNI form), as gym-microrts' `microrts_ai.py` names it.
    fn class(self) -> &'static str {
        match self {
            Bot::CoacAI => "ai/coac/CoacAI",
            Bot::Tiamat => "ai/competition/tiamat/Tiamat",
            Bot::MixedBot => "ai/JZ/MixedBot",
            Bot::WorkerRush => "ai/abstraction/WorkerRush",
            Bot::LightRush => "ai/abstraction/LightRush",
            Bot::RandomBiasedAI => "ai/RandomBiasedAI",
            Bot::RandomAI => "ai/RandomBiasedSingleUnitAI",
            Bot::NaiveMCTS => "ai/mcts/naivemcts/NaiveMCTS",
            Bot::PassiveAI => "ai/PassiveAI",
            Bot::Izanagi => "ai/competition/IzanagiBot/Izanagi",
            Bot::Droplet => "GNS/Droplet",
            Bot::Mayari => "mayariBot/mayari",
            Bot::GuidedRojoA3N => "ai/competition/GRojoA3N/GuidedRojoA3N",
            Bot::SelfPlay => unreachable!("self-play games have no bot class"),
        }
    }

    /// Whether the bot is built with `new Bot()` (gym-microrts: RandomBiasedAI, RandomAI,
    /// PassiveAI) rather than `new Bot(utt)`.
    fn no_arg(self) -> bool {
        matches!(self, Bot::RandomBiasedAI | Bot::RandomAI | Bot::PassiveAI)
    }
}

impl std::fmt::Display for Bot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Bot {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Bot::ALL
            .into_iter()
            .chain([Bot::SelfPlay])
            .find(|b| b.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown microRTS bot `{s}`; the bots are {}, or SelfPlay (the policy \
                     plays both sides)",
                    Bot::ALL.map(|b| b.name()).join(", ")
                )
            })
    }
}

/// Opponents per env from `Bot:count,Bot:count,...` (a bare `Bot` counts 1), in order:
/// `CoacAI:18,RandomBiasedAI:2` is 20 envs, the first 18 against CoacAI.
pub fn parse_opponents(s: &str) -> Result<Vec<Bot>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, count) = match part.split_once(':') {
            Some((n, c)) => (
                n.trim(),
                c.trim().parse::<usize>().map_err(|_| {
                    format!(
                        "opponents: `{part}` should be BOT:COUNT with a whole count, e.g. CoacAI:18"
                    )
                })?,
            ),
            None => (part, 1),
        };
        let bot: Bot = name.parse()?;
        out.extend(std::iter::repeat_n(bot, count));
    }
    if out.is_empty() {
        return Err("opponents: name at least one bot, e.g. `CoacAI:18,RandomBiasedAI:2`".into());
    }
    Ok(out)
}

/// What a set of microRTS games is: map, opponents (one per env), limits and rewards.
#[derive(Debug, Clone, PartialEq)]
pub struct MicroRtsConfig {
    /// A map name (`basesWorkers16x16`: looked up under `maps/`) or a path relative to the
    /// engine folder (`maps/16x16/basesWorkers16x16.xml`).
    pub map: String,
    /// The bot each env plays against, in order; a [`Bot::SelfPlay`] entry is one game the
    /// policy plays against itself, two envs (player 0, then player 1), placed before the
    /// bot envs (the engine's order).
    pub opponents: Vec<Bot>,
    pub max_steps: usize,
    pub reward_weights: [f64; 6],
    /// The engine folder (`microrts.jar`, `lib/bots`, `maps`); `None`: [`default_root`].
    pub root: Option<PathBuf>,
    /// Threads the engine steps the games on (0: on the calling thread).
    pub threads: usize,
}

impl MicroRtsConfig {
    pub fn new(map: &str, opponents: Vec<Bot>) -> Self {
        MicroRtsConfig {
            map: map.to_string(),
            opponents,
            max_steps: DEFAULT_MAX_STEPS,
            reward_weights: DEFAULT_REWARD_WEIGHTS,
            root: None,
            threads: 0,
        }
    }

    /// The games an env id names: `MicroRTS-<map>-vs-<Bot>`, `n` envs against that bot.
    pub fn from_id(id: &str, n: usize) -> Result<Self, EnvError> {
        let (map, bot) = parse_id(id)?;
        Ok(Self::new(&map, vec![bot; n]))
    }

    /// Game `index` of `id` with keyword arguments (`--env-arg KEY=VALUE`): `opponents`
    /// (a mix as [`parse_opponents`] reads it; game i plays the (i mod length)-th bot of the
    /// list, so `CoacAI:18,RandomBiasedAI:2,LightRush:2,WorkerRush:2` over 24 envs is the
    /// reference mix), `max_steps` (the engine's time limit, default 2000) and
    /// `reward_weights` (6 numbers, default `10,1,1,0.2,1,4`).
    pub fn from_args(id: &str, args: &super::EnvArgs, index: usize) -> Result<Self, EnvError> {
        let mut c = Self::from_id(id, 1)?;
        let bad = |why: String| EnvError::Backend {
            env: id.to_string(),
            reason: why,
        };
        for (k, v) in args {
            match k.as_str() {
                "opponents" => {
                    let mix = parse_opponents(v).map_err(bad)?;
                    c.opponents = vec![mix[index % mix.len()]];
                }
                "max_steps" => {
                    c.max_steps = v.parse::<usize>().ok().filter(|x| *x > 0).ok_or_else(|| {
                        bad(format!(
                            "max_steps = `{v}`: give a whole number of steps ≥ 1"
                        ))
                    })?;
                }
                "reward_weights" => {
                    let w: Vec<f64> = v
                        .split(',')
                        .map(|x| x.trim().parse::<f64>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| bad(format!("reward_weights = `{v}`: give 6 numbers")))?;
                    c.reward_weights = w.try_into().map_err(|w: Vec<f64>| {
                        bad(format!(
                            "reward_weights: give 6 numbers ({}), got {}",
                            REWARD_NAMES.join(", "),
                            w.len()
                        ))
                    })?;
                }
                _ => {
                    return Err(bad(format!(
                        "unknown argument `{k}`: microRTS takes opponents, max_steps, \
                         reward_weights"
                    )));
                }
            }
        }
        Ok(c)
    }

    /// The environment id of these games (the first opponent names it).
    pub fn id(&self) -> String {
        let map = Path::new(&self.map)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.map.clone());
        let bot = self.opponents.first().map(|b| b.name()).unwrap_or("none");
        super::microrts_id(&map, bot)
    }
}

/// Splits `MicroRTS-<map>-vs-<Bot>` into the map name and the bot.
pub fn parse_id(id: &str) -> Result<(String, Bot), EnvError> {
    let bad = |why: String| EnvError::Backend {
        env: id.to_string(),
        reason: why,
    };
    let (map, bot) = super::split_microrts_id(id)
        .ok_or_else(|| bad("a microRTS id is `MicroRTS-<map>-vs-<Bot>`, e.g. `MicroRTS-basesWorkers16x16-vs-CoacAI`".into()))?;
    let bot = bot.parse::<Bot>().map_err(bad)?;
    if map.is_empty() {
        return Err(bad("the map name is empty".into()));
    }
    Ok((map.to_string(), bot))
}

/// The engine folder's path of a map: a path ending in `.xml` as given, else the first
/// `maps/**/<name>.xml`. The error lists maps with a similar name.
pub fn find_map(root: &Path, map: &str) -> Result<String, EnvError> {
    let bad = |reason: String| EnvError::Backend {
        env: format!("MicroRTS map {map}"),
        reason,
    };
    if map.ends_with(".xml") {
        if root.join(map).is_file() {
            return Ok(map.to_string());
        }
        return Err(bad(format!("no file {}", root.join(map).display())));
    }
    let mut all = Vec::new();
    let mut stack = vec![root.join("maps")];
    while let Some(dir) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "xml") {
                all.push(p);
            }
        }
    }
    if all.is_empty() {
        return Err(bad(format!(
            "no maps under {}: run `bash scripts/fetch-microrts.sh`",
            root.join("maps").display()
        )));
    }
    all.sort();
    if let Some(p) = all.iter().find(|p| p.file_stem().is_some_and(|s| s == map)) {
        return Ok(p
            .strip_prefix(root)
            .unwrap_or(p)
            .to_string_lossy()
            .into_owned());
    }
    let key = map.to_ascii_lowercase();
    let similar: Vec<String> = all
        .iter()
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .filter(|s| {
            let s = s.to_ascii_lowercase();
            s.contains(&key) || key.contains(&s) || s.get(..6) == key.get(..6)
        })
        .take(12)
        .collect();
    Err(bad(format!(
        "no map `{map}` under {}{}",
        root.join("maps").display(),
        if similar.is_empty() {
            String::new()
        } else {
            format!("; similar: {}", similar.join(", "))
        }
    )))
}

/// Width and height of a map file (`<rts.PhysicalGameState width=".." height="..">`).
pub fn map_size(file: &Path) -> Result<(usize, usize), EnvError> {
    let bad = |reason: String| EnvError::Backend {
        env: format!("MicroRTS map {}", file.display()),
        reason,
    };
    let text = std::fs::read_to_string(file).map_err(|e| bad(e.to_string()))?;
    let head = text
        .find("PhysicalGameState")
        .map(|i| &text[i..])
        .and_then(|t| t.find('>').map(|j| &t[..j]))
        .ok_or_else(|| bad("not a microRTS map (no rts.PhysicalGameState element)".into()))?;
    let attr = |name: &str| -> Result<usize, EnvError> {
        let key = format!("{name}=\"");
        let i = head
            .find(&key)
            .ok_or_else(|| bad(format!("no {name} attribute")))?;
        let v = &head[i + key.len()..];
        v[..v.find('"').unwrap_or(v.len())]
            .parse()
            .map_err(|_| bad(format!("{name} is not a whole number")))
    };
    Ok((attr("width")?, attr("height")?))
}

/// The spaces of a `height × width` map: observations `Box(0, 1, H·W·27)` (cells row-major,
/// channels last), actions `MultiDiscrete` of the 7 components per cell.
pub fn spaces(height: usize, width: usize) -> (Space, Space) {
    let cells = height * width;
    (
        Space::Box {
            low: vec![0.0; cells * OBS_CHANNELS],
            high: vec![1.0; cells * OBS_CHANNELS],
        },
        Space::MultiDiscrete(
            (0..cells)
                .flat_map(|_| ACTION_COMPONENTS)
                .collect::<Vec<usize>>(),
        ),
    )
}

/// The board drawn from one env's observation (`H × W × 27` one-hot planes: hit points 0–4,
/// resources 0–4, owner 0–2, unit type + 1 (0 empty) 0–7, current action 0–5).
pub fn board(obs: &[f32], width: usize, height: usize) -> RenderState {
    let hot = |c: &[f32], from: usize, n: usize| -> u8 {
        (0..n).find(|&i| c[from + i] > 0.5).unwrap_or(0) as u8
    };
    let cells = obs
        .chunks_exact(OBS_CHANNELS)
        .take(width * height)
        .map(|c| {
            let kind = hot(c, 13, 8);
            // The engine reports resources as owned by player 1; they belong to nobody.
            let owner = if kind <= 1 { 0 } else { hot(c, 10, 3) };
            [owner, kind, hot(c, 0, 5), hot(c, 5, 5)]
        })
        .collect();
    RenderState::Board {
        width,
        height,
        cells,
    }
}

/// Uniformly random valid actions (what `tests/golden/gen_microrts.py` plays): per source cell
/// an action type among the valid ones, then each parameter among its valid values (0 where
/// none is); other cells get zeros. `mask`/`source`/`out` as [`MicroRtsVecEnv`] has them.
pub fn sample_valid_actions(
    mask: &[i32],
    source: &[bool],
    rng: &mut impl rand::Rng,
    out: &mut [i32],
) {
    let k = ACTION_COMPONENTS.len();
    out.fill(0);
    let mut valid = Vec::with_capacity(49);
    for (cell, is_source) in source.iter().enumerate() {
        if !*is_source {
            continue;
        }
        let m = &mask[cell * MASK_DIM..][..MASK_DIM];
        let mut off = 0;
        for (c, n) in ACTION_COMPONENTS.into_iter().enumerate() {
            valid.clear();
            valid.extend((0..n).filter(|i| m[off + i] != 0));
            if !valid.is_empty() {
                out[cell * k + c] = valid[rng.random_range(0..valid.len())] as i32;
            }
            off += n;
        }
    }
}

/// Seconds per JNI round trip of a trivial static Java call (`Math.abs`), the floor under
/// every call [`MicroRtsVecEnv`] makes (`benches/microrts.rs` reports it).
pub fn jni_call_seconds(iters: usize) -> Result<f64, EnvError> {
    let vm = jvm::jvm(&default_root())?;
    vm.attach_current_thread(|env| -> jni::errors::Result<f64> {
        let t0 = std::time::Instant::now();
        for i in 0..iters {
            env.call_static_method(
                jni_str!("java/lang/Math"),
                jni_str!("abs"),
                jni_sig!("(I)I"),
                &[JValue::Int(-(i as i32))],
            )?;
        }
        Ok(t0.elapsed().as_secs_f64() / iters.max(1) as f64)
    })
    .map_err(|e| java_err("microRTS", "JNI round trip", e))
}

/// N microRTS games against bots (and self-play games, two envs each), stepped together by
/// the engine.
pub struct MicroRtsVecEnv {
    config: MicroRtsConfig,
    id: String,
    map_path: String,
    height: usize,
    width: usize,
    jvm: &'static jni::JavaVM,
    client: Global<JObject<'static>>,
    players: Global<JIntArray<'static>>,
    // Shared with the JVM through direct buffers: allocated once, never resized or moved.
    obs_raw: Box<[i32]>,
    mask_raw: Box<[i32]>,
    act_raw: Box<[i32]>,
    obs: Vec<f32>,
    source: Vec<bool>,
    reward: Vec<f64>,
    raw_reward: Vec<[f64; 6]>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    episode_steps: Vec<usize>,
    /// Envs that play as player 1 (the second seat of each self-play game).
    player1: Vec<bool>,
    needs_reset: bool,
    closed: bool,
}

/// What one step of [`MicroRtsVecEnv`] returns; slices have one entry per env (`obs`, `mask`
/// per cell).
pub struct MicroRtsStep<'a> {
    /// `n × H × W × 27` one-hot observation.
    pub obs: &'a [f32],
    /// `n × H·W × 78`: the valid values of each action component per cell (1 valid, 0 not).
    pub mask: &'a [i32],
    /// `n × H·W`: cells holding an own unit that can be given an action.
    pub source: &'a [bool],
    pub reward: &'a [f64],
    pub raw_reward: &'a [[f64; 6]],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
}

fn java_err(env_id: &str, what: &str, e: jni::errors::Error) -> EnvError {
    let reason = match &e {
        jni::errors::Error::CaughtJavaException { name, msg, .. } => {
            format!("{what}: Java exception {name}: {msg}")
        }
        other => format!("{what}: {other}"),
    };
    EnvError::Backend {
        env: env_id.to_string(),
        reason,
    }
}

fn int_buffer<'a>(env: &mut jni::Env<'a>, mem: &mut [i32]) -> jni::errors::Result<JObject<'a>> {
    // SAFETY: `mem` is a heap buffer owned by the MicroRtsVecEnv that outlives the Java client
    // (the client is closed in Drop before the buffers are freed) and is never reallocated.
    let bb = unsafe { env.new_direct_byte_buffer(mem.as_mut_ptr() as *mut u8, mem.len() * 4)? };
    let order = env
        .call_static_method(
            jni_str!("java/nio/ByteOrder"),
            jni_str!("nativeOrder"),
            jni_sig!("()Ljava/nio/ByteOrder;"),
            &[],
        )?
        .l()?;
    let bb = env
        .call_method(
            &bb,
            jni_str!("order"),
            jni_sig!("(Ljava/nio/ByteOrder;)Ljava/nio/ByteBuffer;"),
            &[JValue::Object(&order)],
        )?
        .l()?;
    env.call_method(
        &bb,
        jni_str!("asIntBuffer"),
        jni_sig!("()Ljava/nio/IntBuffer;"),
        &[],
    )?
    .l()
}

/// Has the engine write the current masks into the shared mask buffer (before every step,
/// as the engine requires).
fn fetch_masks(
    env: &mut jni::Env<'_>,
    client: &Global<JObject<'static>>,
) -> jni::errors::Result<()> {
    env.call_method(
        client.as_obj(),
        jni_str!("getMasks"),
        jni_sig!("(I)V"),
        &[JValue::Int(0)],
    )?;
    Ok(())
}

impl MicroRtsVecEnv {
    /// Starts the JVM (first use), finds the map and builds the games; [`Self::reset`] next.
    pub fn new(config: MicroRtsConfig) -> Result<Self, EnvError> {
        let id = config.id();
        // Self-play games first (two envs each: player 0, then player 1), as the engine
        // orders them; then one env per bot.
        let games = config
            .opponents
            .iter()
            .filter(|b| **b == Bot::SelfPlay)
            .count();
        let bots: Vec<Bot> = config
            .opponents
            .iter()
            .copied()
            .filter(|b| *b != Bot::SelfPlay)
            .collect();
        let n = 2 * games + bots.len();
        if n == 0 {
            return Err(EnvError::Backend {
                env: id,
                reason: "needs at least one opponent (one env per opponent)".into(),
            });
        }
        if config.max_steps == 0 {
            return Err(EnvError::Backend {
                env: id,
                reason: "max_steps must be at least 1".into(),
            });
        }
        if let Some((i, w)) = config
            .reward_weights
            .iter()
            .enumerate()
            .find(|(_, w)| !w.is_finite())
        {
            return Err(EnvError::Backend {
                env: id,
                reason: format!(
                    "reward weight {i} ({}) is {w}: the weights must be finite",
                    REWARD_NAMES[i]
                ),
            });
        }
        let root = config.root.clone().unwrap_or_else(default_root);
        let jvm = jvm::jvm(&root)?;
        let map_path = find_map(&root, &config.map)?;
        let (width, height) = map_size(&root.join(&map_path))?;
        let cells = width * height;
        let mut obs_raw = vec![0i32; n * cells * OBS_CHANNELS].into_boxed_slice();
        let mut mask_raw = vec![0i32; n * cells * MASK_DIM].into_boxed_slice();
        let mut act_raw = vec![0i32; n * cells * ACTION_COMPONENTS.len()].into_boxed_slice();
        let root_str = root.to_string_lossy().into_owned();
        let (client, players) = jvm
            .attach_current_thread(|env| -> jni::errors::Result<_> {
                let utt =
                    env.new_object(jni_str!("rts/units/UnitTypeTable"), jni_sig!("()V"), &[])?;
                let rfs = env.new_object_array(
                    6,
                    jni_str!("ai/rewardfunction/RewardFunctionInterface"),
                    JObject::null(),
                )?;
                let classes = [
                    jni_str!("ai/rewardfunction/WinLossRewardFunction"),
                    jni_str!("ai/rewardfunction/ResourceGatherRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceWorkerRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceBuildingRewardFunction"),
                    jni_str!("ai/rewardfunction/AttackRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceCombatUnitRewardFunction"),
                ];
                for (i, c) in classes.into_iter().enumerate() {
                    let rf = env.new_object(c, jni_sig!("()V"), &[])?;
                    rfs.set_element(env, i, &rf)?;
                }
                let ais = env.new_object_array(
                    bots.len() as i32,
                    jni_str!("ai/core/AI"),
                    JObject::null(),
                )?;
                for (i, bot) in bots.iter().enumerate() {
                    let class = jni::strings::JNIString::from(bot.class());
                    let ai = if bot.no_arg() {
                        env.new_object(&class, jni_sig!("()V"), &[])?
                    } else {
                        env.new_object(
                            &class,
                            jni_sig!("(Lrts/units/UnitTypeTable;)V"),
                            &[JValue::Object(&utt)],
                        )?
                    };
                    ais.set_element(env, i, &ai)?;
                }
                let jroot = env.new_string(&root_str)?;
                let jmap = env.new_string(&map_path)?;
                let ob = int_buffer(env, &mut obs_raw)?;
                let mb = int_buffer(env, &mut mask_raw)?;
                let ab = int_buffer(env, &mut act_raw)?;
                let client = env.new_object(
                    jni_str!("tests/JNIGridnetSharedMemVecClient"),
                    jni_sig!("(III[Lai/rewardfunction/RewardFunctionInterface;Ljava/lang/String;Ljava/lang/String;[Lai/core/AI;Lrts/units/UnitTypeTable;ZLjava/nio/IntBuffer;Ljava/nio/IntBuffer;Ljava/nio/IntBuffer;I)V"),
                    &[
                        JValue::Int(2 * games as i32),
                        JValue::Int(bots.len() as i32),
                        JValue::Int(config.max_steps as i32),
                        JValue::Object(&rfs),
                        JValue::Object(&jroot),
                        JValue::Object(&jmap),
                        JValue::Object(&ais),
                        JValue::Object(&utt),
                        JValue::Bool(false),
                        JValue::Object(&ob),
                        JValue::Object(&mb),
                        JValue::Object(&ab),
                        JValue::Int(config.threads as i32),
                    ],
                )?;
                let players = env.new_int_array(n)?;
                Ok((env.new_global_ref(client)?, env.new_global_ref(players)?))
            })
            .map_err(|e| java_err(&id, "starting the games", e))?;
        Ok(MicroRtsVecEnv {
            id,
            map_path,
            height,
            width,
            jvm,
            client,
            players,
            obs_raw,
            mask_raw,
            act_raw,
            obs: vec![0.0; n * cells * OBS_CHANNELS],
            source: vec![false; n * cells],
            reward: vec![0.0; n],
            raw_reward: vec![[0.0; 6]; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            episode_steps: vec![0; n],
            player1: (0..n).map(|e| e < 2 * games && e % 2 == 1).collect(),
            needs_reset: true,
            closed: false,
            config,
        })
    }

    /// Envs: two per self-play game (first), one per bot.
    pub fn num_envs(&self) -> usize {
        self.reward.len()
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn width(&self) -> usize {
        self.width
    }
    pub fn id(&self) -> &str {
        &self.id
    }
    pub fn config(&self) -> &MicroRtsConfig {
        &self.config
    }
    /// The map's path inside the engine folder.
    pub fn map_path(&self) -> &str {
        &self.map_path
    }
    /// `n × H × W × 27` one-hot observation of the current step.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// `n × H·W × 78` mask of the current step (1 valid, 0 not; the engine's own buffer).
    pub fn mask(&self) -> &[i32] {
        &self.mask_raw
    }
    /// `n × H·W`: cells whose unit can be given an action now.
    pub fn source(&self) -> &[bool] {
        &self.source
    }

    /// Starts every game afresh. (The engine's games are deterministic given the bots; the
    /// seeded randomness of a run is the policy's.)
    pub fn reset(&mut self) -> Result<&[f32], EnvError> {
        let (client, players) = (&self.client, &self.players);
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.call_method(
                    client.as_obj(),
                    jni_str!("reset"),
                    jni_sig!("([I)Lai/jni/Responses;"),
                    &[JValue::Object(players.as_obj())],
                )?;
                fetch_masks(env, client)?;
                Ok(())
            })
            .map_err(|e| java_err(&self.id, "reset", e))?;
        self.episode_steps.iter_mut().for_each(|s| *s = 0);
        self.needs_reset = false;
        self.decode();
        Ok(&self.obs)
    }

    /// Applies `actions` (`n × H·W × 7` component values; only cells with an own unit that can
    /// act are read) and returns the next step.
    pub fn step(&mut self, actions: &[i32]) -> Result<MicroRtsStep<'_>, EnvError> {
        self.step_engine(actions)?;
        self.decode();
        Ok(MicroRtsStep {
            obs: &self.obs,
            mask: &self.mask_raw,
            source: &self.source,
            reward: &self.reward,
            raw_reward: &self.raw_reward,
            terminated: &self.terminated,
            truncated: &self.truncated,
        })
    }

    /// [`Self::step`] without decoding the observation and mask into pgae's encoding (the
    /// engine's own buffers are updated): what `benches/microrts.rs` times as the engine's
    /// share. Rewards and done flags are read.
    pub fn step_engine(&mut self, actions: &[i32]) -> Result<(), EnvError> {
        if self.closed {
            return Err(EnvError::Backend {
                env: self.id.clone(),
                reason: "the games were closed".into(),
            });
        }
        if self.needs_reset {
            return Err(EnvError::NotReset {
                env: self.id.clone(),
            });
        }
        let k = ACTION_COMPONENTS.len();
        if actions.len() != self.act_raw.len() {
            return Err(EnvError::BadAction {
                env: self.id.clone(),
                expected: format!(
                    "{} envs × {} cells × {k} components = {} values",
                    self.num_envs(),
                    self.height * self.width,
                    self.act_raw.len()
                ),
                got: format!("{} values", actions.len()),
            });
        }
        if let Some((i, &a)) = actions
            .iter()
            .enumerate()
            .find(|&(i, &a)| a < 0 || a as usize >= ACTION_COMPONENTS[i % k])
        {
            let cell = (i / k) % (self.height * self.width);
            return Err(EnvError::BadAction {
                env: self.id.clone(),
                expected: format!(
                    "component {} of a cell's action in 0..{}",
                    i % k,
                    ACTION_COMPONENTS[i % k]
                ),
                got: format!(
                    "{a} at env {}, cell {cell}",
                    i / k / (self.height * self.width)
                ),
            });
        }
        self.act_raw.copy_from_slice(actions);
        let n = self.num_envs();
        let (client, players) = (&self.client, &self.players);
        let raw = &mut self.raw_reward;
        let mut done = vec![false; n];
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.with_local_frame(16 + 2 * n, |env| -> jni::errors::Result<()> {
                    let r = env
                        .call_method(
                            client.as_obj(),
                            jni_str!("gameStep"),
                            jni_sig!("([I)Lai/jni/Responses;"),
                            &[JValue::Object(players.as_obj())],
                        )?
                        .l()?;
                    let rew = env
                        .get_field(&r, jni_str!("reward"), jni_sig!("[[D"))?
                        .l()?;
                    let rew = unsafe { JObjectArray::<JObject>::from_raw(env, rew.into_raw()) };
                    let dn = env.get_field(&r, jni_str!("done"), jni_sig!("[[Z"))?.l()?;
                    let dn = unsafe { JObjectArray::<JObject>::from_raw(env, dn.into_raw()) };
                    let mut flag = [false; 1];
                    for e in 0..n {
                        let re = rew.get_element(env, e)?;
                        let re = unsafe { JDoubleArray::from_raw(env, re.into_raw()) };
                        re.get_region(env, 0, &mut raw[e])?;
                        let de = dn.get_element(env, e)?;
                        let de = unsafe { JBooleanArray::from_raw(env, de.into_raw()) };
                        de.get_region(env, 0, &mut flag)?;
                        done[e] = flag[0];
                    }
                    fetch_masks(env, client)?;
                    Ok(())
                })
            })
            .map_err(|e| java_err(&self.id, "step", e))?;
        for e in 0..n {
            self.episode_steps[e] += 1;
            let r = &self.raw_reward[e];
            self.reward[e] = r
                .iter()
                .zip(&self.config.reward_weights)
                .map(|(a, b)| a * b)
                .sum();
            let cut = done[e] && r[0] == 0.0 && self.episode_steps[e] >= self.config.max_steps;
            self.truncated[e] = cut;
            self.terminated[e] = done[e] && !cut;
            if done[e] {
                self.episode_steps[e] = 0;
            }
        }
        Ok(())
    }

    /// The engine's buffers into gym-microrts' encoding: its shared-memory client leaves a
    /// plane group all zero where the Python env one-hot encodes the value 0, and gives no
    /// source bit (a cell is a source where any of its 78 entries is valid). The mask is the
    /// engine's buffer itself (0/1), read in place.
    fn decode(&mut self) {
        const OFFSETS: [usize; 5] = [0, 5, 10, 13, 21];
        let cells = self.height * self.width;
        for (i, (src, dst)) in self
            .obs_raw
            .chunks_exact(OBS_CHANNELS)
            .zip(self.obs.chunks_exact_mut(OBS_CHANNELS))
            .enumerate()
        {
            let src: &[i32; OBS_CHANNELS] = src.try_into().expect("27 channels");
            let dst: &mut [f32; OBS_CHANNELS] = dst.try_into().expect("27 channels");
            for (o, p) in OFFSETS.into_iter().zip(PLANES) {
                let mut any = 0;
                for i in o..o + p {
                    let v = (src[i] != 0) as i32;
                    any |= v;
                    dst[i] = v as f32;
                }
                if any == 0 {
                    dst[o] = 1.0;
                }
            }
            // gym-microrts' quirk, kept for parity: seen as player 1, a resource (unit type
            // 0, plane value 1) shows owner 1 ("self") where the shared-memory client gives 0.
            if self.player1[i / cells] && dst[14] == 1.0 {
                dst[10..13].copy_from_slice(&[0.0, 1.0, 0.0]);
            }
        }
        for (m, s) in self
            .mask_raw
            .chunks_exact(MASK_DIM)
            .zip(self.source.iter_mut())
        {
            let m: &[i32; MASK_DIM] = m.try_into().expect("78 mask entries");
            *s = m.iter().fold(0, |a, &x| a | x) != 0;
        }
    }

    /// Decodes the engine's buffers after [`Self::step_engine`] (what [`Self::step`] does).
    pub fn refresh(&mut self) {
        self.decode();
    }

    /// Ends the games (also done on drop).
    pub fn close(&mut self) -> Result<(), EnvError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        let client = &self.client;
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.call_method(client.as_obj(), jni_str!("close"), jni_sig!("()V"), &[])?;
                Ok(())
            })
            .map_err(|e| java_err(&self.id, "close", e))
    }
}

impl Drop for MicroRtsVecEnv {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            tracing::warn!("{e}");
        }
    }
}

/// One microRTS game as an [`Env`] (what `env::make("MicroRTS-<map>-vs-<Bot>")` builds), so
/// [`crate::env::VecEnv`] can step games one at a time, as Algorithm 1 needs when the windows
/// of the envs drift apart. Each game has its own engine client and shared buffers.
///
/// Differences from the other envs, all from the engine: the seed is ignored (games are
/// deterministic given the bots; RandomBiasedAI draws from Java's own generator); a finished
/// game is restarted by the engine inside the step, so the observation after a done step is
/// the next game's first and the reset that follows restarts it once more (same position);
/// a game cannot be saved or restored ([`Env::restore`] is refused: a microRTS run cannot be
/// resumed from a checkpoint).
pub struct MicroRtsGame {
    inner: MicroRtsVecEnv,
    spec: EnvSpec,
    actions: Vec<i32>,
}

impl MicroRtsGame {
    /// `config` with exactly one opponent: one game against a bot, or one self-play game
    /// ([`Bot::SelfPlay`]: two seats, player 0 and player 1).
    pub fn new(config: MicroRtsConfig) -> Result<Self, EnvError> {
        if config.opponents.len() != 1 {
            return Err(EnvError::Backend {
                env: config.id(),
                reason: format!(
                    "a MicroRtsGame is one game (one opponent), got {}",
                    config.opponents.len()
                ),
            });
        }
        let max_steps = config.max_steps;
        let inner = MicroRtsVecEnv::new(config)?;
        let (observation_space, action_space) = spaces(inner.height(), inner.width());
        let spec = EnvSpec {
            id: inner.id().to_string(),
            observation_space,
            action_space,
            dt: 1.0,
            max_episode_steps: Some(max_steps),
            reward_threshold: None,
            grid: Some([inner.height(), inner.width(), OBS_CHANNELS]),
        };
        let actions =
            vec![0; inner.num_envs() * inner.height() * inner.width() * ACTION_COMPONENTS.len()];
        Ok(MicroRtsGame {
            inner,
            spec,
            actions,
        })
    }

    /// The engine side (raw rewards of the last step, source cells, map size).
    pub fn game(&self) -> &MicroRtsVecEnv {
        &self.inner
    }

    /// The 6 raw rewards of the last step ([`REWARD_NAMES`]).
    pub fn raw_reward(&self) -> [f64; 6] {
        self.inner.raw_reward[0]
    }
}

impl MicroRtsGame {
    /// `obs`/`actions` of one seat's share of the engine's buffers.
    fn seat_len(&self) -> usize {
        self.inner.height() * self.inner.width()
    }

    fn transition(&self, seat: usize) -> Transition {
        Transition {
            reward: self.inner.reward[seat],
            terminated: self.inner.terminated[seat],
            truncated: self.inner.truncated[seat],
        }
    }

    /// Seat `seat`'s action into the engine's action buffer.
    fn put_action(&mut self, seat: usize, action: &Action) -> Result<(), EnvError> {
        let Action::MultiDiscrete(a) = *action else {
            return Err(EnvError::BadAction {
                env: self.spec.id.clone(),
                expected: self.spec.action_space.to_string(),
                got: format!("{action:?}").chars().take(60).collect(),
            });
        };
        super::check_action(&self.spec, action)?;
        let k = self.seat_len() * ACTION_COMPONENTS.len();
        for (d, x) in self.actions[seat * k..(seat + 1) * k].iter_mut().zip(a) {
            *d = *x as i32;
        }
        Ok(())
    }
}

impl Env for MicroRtsGame {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Every seat's first observation (self-play: player 0's, then player 1's).
    fn reset(&mut self, _seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        obs.copy_from_slice(self.inner.reset()?);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        if self.seats() > 1 {
            return Err(EnvError::Backend {
                env: self.spec.id.clone(),
                reason: "a self-play game steps both players at once (Env::step_seats)".into(),
            });
        }
        self.put_action(0, &action)?;
        let s = self.inner.step(&self.actions)?;
        obs.copy_from_slice(s.obs);
        Ok(self.transition(0))
    }

    fn seats(&self) -> usize {
        self.inner.num_envs()
    }

    fn step_seats(
        &mut self,
        actions: &[Action],
        obs: &mut [f32],
        out: &mut Vec<Transition>,
    ) -> Result<(), EnvError> {
        let seats = self.seats();
        if actions.len() != seats {
            return Err(EnvError::BadAction {
                env: self.spec.id.clone(),
                expected: format!("one action per seat ({seats})"),
                got: format!("{} actions", actions.len()),
            });
        }
        for (seat, a) in actions.iter().enumerate() {
            self.put_action(seat, a)?;
        }
        let s = self.inner.step(&self.actions)?;
        obs.copy_from_slice(s.obs);
        out.clear();
        out.extend((0..seats).map(|seat| self.transition(seat)));
        Ok(())
    }

    fn action_mask(&self) -> Option<&[i32]> {
        self.seat_action_mask(0)
    }

    fn seat_action_mask(&self, seat: usize) -> Option<&[i32]> {
        let k = self.seat_len() * MASK_DIM;
        self.inner.mask().get(seat * k..(seat + 1) * k)
    }

    fn reward_terms(&self) -> Option<&[f64]> {
        self.seat_reward_terms(0)
    }

    fn seat_reward_terms(&self, seat: usize) -> Option<&[f64]> {
        self.inner.raw_reward.get(seat).map(|r| &r[..])
    }

    fn render_state(&self) -> Option<RenderState> {
        Some(board(
            self.inner.obs(),
            self.inner.width(),
            self.inner.height(),
        ))
    }

    fn reward_term_names(&self) -> &'static [&'static str] {
        &REWARD_NAMES
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: Vec::new(),
            extra: Vec::new(),
            rng: [0; 4],
        }
    }

    fn restore(&mut self, _snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        Err(EnvError::BadSnapshot {
            env: self.spec.id.clone(),
            reason: "a microRTS game cannot be restored (the Java engine exports no game \
                     state): start the run afresh instead of resuming it"
                .into(),
        })
    }
}
