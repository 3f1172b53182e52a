//! PPO with partial GAE on burn: hyperparameters, the actor-critic, the learner, the rollout
//! buffer with the carried tail, and running normalizers. The PPO loss and the other fused
//! operations the update runs on are in [`fused`].

pub mod agent;
pub mod buffer;
pub mod config;
pub mod device;
pub mod fused;
#[cfg(not(target_arch = "wasm32"))]
pub mod gridnet;
pub mod model;
pub mod normalize;
pub mod policy;

pub use agent::{Agent, DeviceKind, StepStats};
pub use buffer::{RolloutBuffer, RolloutWindow, TrainBatch};
pub use config::{PpoConfig, PpoOverrides, Preset};
pub use fused::loss::{LossCoefs, LossOutput, LossTargets};
