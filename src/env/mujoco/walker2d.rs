//! Walker2d-v5 (`gymnasium/envs/mujoco/walker2d_v5.py`, default arguments).

use super::task::{QvelNoise, Rules, healthy_reward};

pub(super) struct Walker2d;

impl Rules for Walker2d {
    fn id(&self) -> &'static str {
        "Walker2d-v5"
    }
    fn xml(&self) -> &'static str {
        include_str!("../../../assets/mujoco/walker2d_v5.xml")
    }
    fn summary(&self) -> &'static str {
        "2-D biped: walk forward without falling; 17-d obs, 6 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)"
    }
    fn frame_skip(&self) -> usize {
        4
    }
    fn reward_threshold(&self) -> Option<f64> {
        None
    }
    fn dims(&self) -> (usize, usize, usize) {
        (9, 9, 6)
    }
    fn ctrl_cost_weight(&self) -> f32 {
        0.001
    }
    fn reset_noise_scale(&self) -> f64 {
        0.005
    }
    fn qvel_noise(&self) -> QvelNoise {
        QvelNoise::Uniform
    }
    fn clip_qvel(&self) -> bool {
        true
    }
    /// `0.8 < z < 2`, `−1 < angle < 1`, strict.
    fn is_healthy(&self, qpos: &[f64], _: &[f64]) -> bool {
        let (z, angle) = (qpos[1], qpos[2]);
        0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0
    }
    fn reward(&self, x_velocity: f64, healthy: bool, ctrl_cost: f32, _: &[[f64; 6]]) -> f64 {
        (x_velocity + healthy_reward(healthy)) - ctrl_cost as f64
    }
}
