//! HalfCheetah-v5 (`gymnasium/envs/mujoco/half_cheetah_v5.py`, default arguments).

use super::task::{QvelNoise, Rules};

pub(super) const HALF_CHEETAH: Rules = Rules {
    id: "HalfCheetah-v5",
    xml: include_str!("../../../assets/mujoco/half_cheetah.xml"),
    summary: "2-D cheetah: run forward, never terminates; 17-d obs, 6 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)",
    frame_skip: 5,
    reward_threshold: Some(4800.0),
    dims: (9, 9, 6),
    ctrl_cost_weight: 0.1,
    reset_noise_scale: 0.1,
    qvel_noise: QvelNoise::Normal,
    skipped_qpos: 1,
    clip_qvel: false,
    contact_forces: false,
    terminates: false,
    is_healthy: |_, _| true,
    reward,
};

/// `x_velocity − ctrl_cost` (no health term).
fn reward(x_velocity: f64, _: bool, ctrl_cost: f32, _: &[[f64; 6]]) -> f64 {
    x_velocity - ctrl_cost as f64
}
