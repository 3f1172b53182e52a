//! The integration tests, one test crate (one binary to link instead of one per file): each
//! module is a subject, and `common` holds the independent references they share.

mod common;

mod app_ui;
mod assets;
mod bias_tracker;
mod cli_gae;
mod cli_sweep;
mod cli_train;
mod controls_stress;
mod docs;
mod env_contract;
mod env_parity;
mod envs;
mod fuzz;
mod gae_reference;
mod kills;
mod layers;
mod microrts_parity;
mod microrts_train;
mod mujoco_parity;
mod stats_golden;
mod telemetry_rrd;
mod trainer;
