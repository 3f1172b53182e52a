//! Hopper-v5 (`gymnasium/envs/mujoco/hopper_v5.py`, default arguments).

use super::task::{QvelNoise, Rules, forward_and_healthy};

pub(super) const HOPPER: Rules = Rules {
    id: "Hopper-v5",
    xml: include_str!("../../../assets/mujoco/hopper.xml"),
    summary: "one-legged hopper: move forward without falling; 11-d obs, 3 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)",
    frame_skip: 4,
    reward_threshold: Some(3800.0),
    dims: (6, 6, 3),
    ctrl_cost_weight: 0.001,
    reset_noise_scale: 0.005,
    qvel_noise: QvelNoise::Uniform,
    skipped_qpos: 1,
    clip_qvel: true,
    contact_forces: false,
    terminates: true,
    is_healthy,
    reward: forward_and_healthy,
};

/// `−100 < state[2:] < 100`, `0.7 < z < ∞`, `−0.2 < angle < 0.2`, all strict.
fn is_healthy(qpos: &[f64], qvel: &[f64]) -> bool {
    let (z, angle) = (qpos[1], qpos[2]);
    let state_ok = qpos[2..]
        .iter()
        .chain(qvel)
        .all(|s| -100.0 < *s && *s < 100.0);
    state_ok && 0.7 < z && z < f64::INFINITY && -0.2 < angle && angle < 0.2
}
