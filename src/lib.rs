//! pgae: a lab for partial GAE PPO.
//!
//! * [`gae`]: the advantage estimators over plain slices (truncated GAE, full-episode GAE,
//!   the bias B_t and Algorithm 1's partial windows).
//!
//! See `ARCHITECTURE.md` for how the parts fit together.

// Numeric code here indexes the way the equations do.
#![allow(clippy::needless_range_loop)]

#[cfg(feature = "app")]
pub mod app;
pub mod env;
pub mod events;
#[cfg(not(target_arch = "wasm32"))]
pub mod experiments;
pub mod gae;
pub mod ppo;
#[cfg(not(target_arch = "wasm32"))]
pub mod sweep;
pub mod telemetry;
pub mod trainer;
