//! Ant-v5 (`gymnasium/envs/mujoco/ant_v5.py`, default arguments): contact forces observed
//! and paid for, forward velocity of the torso.

use super::numpy::pairwise_sum;
use super::task::{QvelNoise, Rules, healthy_reward, np_clip};

pub(super) const ANT: Rules = Rules {
    id: "Ant-v5",
    xml: include_str!("../../../assets/mujoco/ant.xml"),
    summary: "quadruped: walk forward, contact forces observed; 105-d obs, 8 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)",
    frame_skip: 5,
    reward_threshold: Some(6000.0),
    dims: (15, 14, 8),
    ctrl_cost_weight: 0.5,
    reset_noise_scale: 0.1,
    qvel_noise: QvelNoise::Normal,
    skipped_qpos: 2,
    clip_qvel: false,
    contact_forces: true,
    terminates: true,
    is_healthy,
    reward,
};

/// A finite state and `0.2 ≤ z ≤ 1` (inclusive).
fn is_healthy(qpos: &[f64], qvel: &[f64]) -> bool {
    let finite = qpos.iter().chain(qvel).all(|s| s.is_finite());
    finite && 0.2 <= qpos[2] && qpos[2] <= 1.0
}

/// The contact cost is the float64 pairwise sum of the clipped `cfrc_ext` of every body, the
/// world included, times 5e-4.
fn reward(x_velocity: f64, healthy: bool, ctrl_cost: f32, cfrc_ext: &[[f64; 6]]) -> f64 {
    let squares: Vec<f64> = cfrc_ext
        .iter()
        .flatten()
        .map(|f| {
            let c = np_clip(*f, -1.0, 1.0);
            c * c
        })
        .collect();
    let contact_cost = 0.0005 * pairwise_sum(&squares);
    (x_velocity + healthy_reward(healthy)) - (ctrl_cost as f64 + contact_cost)
}
