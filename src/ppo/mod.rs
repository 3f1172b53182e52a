//! PPO with partial GAE on burn: hyperparameters, the actor-critic, the loss, the learner,
//! the rollout buffer with the carried tail, and running normalizers.

pub mod adam;
pub mod agent;
pub mod buffer;
pub mod config;
pub mod dense;
pub mod gaussian;
#[cfg(not(target_arch = "wasm32"))]
pub mod gridnet;
pub mod loss;
#[cfg(not(target_arch = "wasm32"))]
pub mod masked;
pub mod model;
pub mod normalize;

pub use agent::{Agent, DeviceKind, StepStats, TrainBatch};
pub use buffer::{RolloutBuffer, RolloutWindow};
pub use config::{PpoConfig, PpoOverrides, Preset};
