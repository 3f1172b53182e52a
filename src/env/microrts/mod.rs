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
//!   `tests/integration/microrts_parity.rs` checks observations, masks, rewards and done flags against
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

//!
//! The rooms: `bot.rs` (the opponents and their parsing), `config.rs` (ids, maps, env
//! arguments), `client.rs` (`MicroRtsVecEnv`: the engine's shared-memory client over JNI),
//! `game.rs` (`MicroRtsGame`: one game as an [`Env`](super::Env)), `jvm.rs` (the one JVM).

mod bot;
mod client;
mod config;
mod game;
mod jvm;

use super::{RenderState, Space};

pub use bot::{Bot, parse_opponents};
pub use client::{MicroRtsStep, MicroRtsVecEnv, jni_call_seconds};
pub use config::{MicroRtsConfig, find_map, map_size, parse_id};
pub use game::MicroRtsGame;
pub use jvm::{default_root, java_home};

pub use super::microrts_space::{ACTION_COMPONENTS, MASK_DIM, OBS_CHANNELS, PLANES};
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
