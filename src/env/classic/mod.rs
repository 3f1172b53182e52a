//! Pure-Rust environments: always built, also for the browser.
//!
//! CartPole-v1, Pendulum-v1 and MountainCarContinuous-v0 are line-by-line ports of
//! Gymnasium 1.4.0 (`gymnasium/envs/classic_control/*.py`), including NumPy's generator for
//! the reset distributions and NumPy's float32/float64 promotion rules where the Python code
//! mixes them, so that the same seed and actions give the same numbers. SparseChain-v0 is
//! pgae's own long-horizon, sparse-reward task.

mod cartpole;
mod mountain_car;
mod pendulum;
mod sparse_chain;

pub use cartpole::CartPole;
pub use mountain_car::MountainCarContinuous;
pub use pendulum::Pendulum;
pub use sparse_chain::SparseChain;

use super::np_random::Pcg64;
use super::{EnvEntry, EnvError};

pub(crate) fn entries() -> Vec<EnvEntry> {
    vec![
        EnvEntry {
            id: "CartPole-v1",
            summary: "balance a pole on a cart; +1 per step, 500 steps max (Gymnasium 1.4.0)",
            build: || Ok(Box::new(CartPole::new())),
            native_only: false,
        },
        EnvEntry {
            id: "Pendulum-v1",
            summary: "swing a pendulum up and hold it; continuous torque, 200 steps (Gymnasium 1.4.0)",
            build: || Ok(Box::new(Pendulum::new())),
            native_only: false,
        },
        EnvEntry {
            id: "MountainCarContinuous-v0",
            summary: "drive an underpowered car up a hill; +100 at the goal, 999 steps (Gymnasium 1.4.0)",
            build: || Ok(Box::new(MountainCarContinuous::new())),
            native_only: false,
        },
        EnvEntry {
            id: "SparseChain-v0",
            summary: "walk a 40-cell chain where moves succeed 1 time in 4; reward 1 only at the goal, 10000 steps max (pgae)",
            build: || Ok(Box::new(SparseChain::new())),
            native_only: false,
        },
    ]
}

/// Gymnasium's `np_random`, reseeded by `reset(seed)`; unseeded it starts as seed 0.
#[derive(Debug, Clone)]
pub(crate) struct Seeding {
    pub rng: Pcg64,
}

impl Default for Seeding {
    fn default() -> Self {
        Self {
            rng: Pcg64::from_seed(0),
        }
    }
}

impl Seeding {
    pub fn reseed(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Pcg64::from_seed(s);
        }
    }
}

pub(crate) fn not_reset(id: &str) -> EnvError {
    EnvError::NotReset {
        env: id.to_string(),
    }
}
