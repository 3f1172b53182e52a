//! HalfCheetah-v5 (`gymnasium/envs/mujoco/half_cheetah_v5.py`, default arguments).

use super::task::{QvelNoise, Rules};

pub(super) struct HalfCheetah;

impl Rules for HalfCheetah {
    fn id(&self) -> &'static str {
        "HalfCheetah-v5"
    }
    fn xml(&self) -> &'static str {
        include_str!("../../../assets/mujoco/half_cheetah.xml")
    }
    fn summary(&self) -> &'static str {
        "2-D cheetah: run forward, never terminates; 17-d obs, 6 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)"
    }
    fn frame_skip(&self) -> usize {
        5
    }
    fn reward_threshold(&self) -> Option<f64> {
        Some(4800.0)
    }
    fn dims(&self) -> (usize, usize, usize) {
        (9, 9, 6)
    }
    fn ctrl_cost_weight(&self) -> f32 {
        0.1
    }
    fn reset_noise_scale(&self) -> f64 {
        0.1
    }
    fn qvel_noise(&self) -> QvelNoise {
        QvelNoise::Normal
    }
    fn is_healthy(&self, _: &[f64], _: &[f64]) -> bool {
        true
    }
    fn terminates(&self) -> bool {
        false
    }
    fn reward(&self, x_velocity: f64, _: bool, ctrl_cost: f32, _: &[[f64; 6]]) -> f64 {
        x_velocity - ctrl_cost as f64
    }
}
