//! pgae: a lab for partial GAE PPO.
//!
//! The modules, bottom to top (no import runs back up; `ARCHITECTURE.md` is the map):
//!
//! * [`palette`]: the colours of every figure (a constant, beside the bottom floor).
//! * [`gae`]: the advantage estimators over plain slices (truncated GAE, full-episode GAE,
//!   the bias B_t by position, Algorithm 1's partial windows, the ε rules).
//! * [`env`]: the `Env` trait with Gymnasium's semantics, `VecEnv`, the classic tasks,
//!   MuJoCo (feature `mujoco`) and microRTS (feature `microrts`), the registry.
//! * [`ppo`]: the hyperparameters (`PpoConfig`, presets, overrides), the networks and their
//!   fused operations (`ppo::fused`), the rollout buffer, the PPO loss.
//! * [`events`]: commands to a trainer and the events it emits; the `EventSink` interface.
//! * [`trainer`]: the training loop as a state machine (collect, estimate, update),
//!   checkpoints, evaluation, the bias tracker.
//! * [`sweep`] (native): sweep files expanded into grids of resolved runs.
//! * [`telemetry`]: event sinks (Rerun, metrics CSV) and the Rerun blueprint.
//! * [`experiments`] (native): a sweep folder read back, with its statistics.
//! * [`app`] (feature `app`): the egui notebook, native and in the browser.
//!
//! The `pgae` binary (`src/cli/`) sits on top of all of them.

// Numeric code here indexes the way the equations do.
#![allow(clippy::needless_range_loop)]

#[cfg(feature = "app")]
pub mod app;
pub mod env;
pub mod events;
#[cfg(not(target_arch = "wasm32"))]
pub mod experiments;
pub mod gae;
pub mod palette;
pub mod ppo;
#[cfg(not(target_arch = "wasm32"))]
pub mod sweep;
pub mod telemetry;
pub mod trainer;
