//! Walker2d-v5 (`gymnasium/envs/mujoco/walker2d_v5.py`, default arguments).

use super::task::{QvelNoise, Rules, forward_and_healthy};

pub(super) const WALKER2D: Rules = Rules {
    id: "Walker2d-v5",
    xml: include_str!("../../../assets/mujoco/walker2d_v5.xml"),
    summary: "2-D biped: walk forward without falling; 17-d obs, 6 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)",
    frame_skip: 4,
    reward_threshold: None,
    dims: (9, 9, 6),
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

/// `0.8 < z < 2`, `−1 < angle < 1`, strict.
fn is_healthy(qpos: &[f64], _: &[f64]) -> bool {
    let (z, angle) = (qpos[1], qpos[2]);
    0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0
}
