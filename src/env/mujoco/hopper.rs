//! Hopper-v5 (`gymnasium/envs/mujoco/hopper_v5.py`, default arguments).

use super::task::{QvelNoise, Rules, healthy_reward};

pub(super) struct Hopper;

impl Rules for Hopper {
    fn id(&self) -> &'static str {
        "Hopper-v5"
    }
    fn xml(&self) -> &'static str {
        include_str!("../../../assets/mujoco/hopper.xml")
    }
    fn summary(&self) -> &'static str {
        "one-legged hopper: move forward without falling; 11-d obs, 3 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)"
    }
    fn frame_skip(&self) -> usize {
        4
    }
    fn reward_threshold(&self) -> Option<f64> {
        Some(3800.0)
    }
    fn dims(&self) -> (usize, usize, usize) {
        (6, 6, 3)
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
    /// `−100 < state[2:] < 100`, `0.7 < z < ∞`, `−0.2 < angle < 0.2`, all strict.
    fn is_healthy(&self, qpos: &[f64], qvel: &[f64]) -> bool {
        let (z, angle) = (qpos[1], qpos[2]);
        let state_ok = qpos[2..]
            .iter()
            .chain(qvel)
            .all(|s| -100.0 < *s && *s < 100.0);
        state_ok && 0.7 < z && z < f64::INFINITY && -0.2 < angle && angle < 0.2
    }
    fn reward(&self, x_velocity: f64, healthy: bool, ctrl_cost: f32, _: &[[f64; 6]]) -> f64 {
        (x_velocity + healthy_reward(healthy)) - ctrl_cost as f64
    }
}
