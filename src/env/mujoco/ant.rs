//! Ant-v5 (`gymnasium/envs/mujoco/ant_v5.py`, default arguments): contact forces observed
//! and paid for, forward velocity of the torso.

use super::numpy::pairwise_sum;
use super::task::{QvelNoise, Rules, healthy_reward, np_clip};

pub(super) struct Ant;

impl Rules for Ant {
    fn id(&self) -> &'static str {
        "Ant-v5"
    }
    fn xml(&self) -> &'static str {
        include_str!("../../../assets/mujoco/ant.xml")
    }
    fn summary(&self) -> &'static str {
        "quadruped: walk forward, contact forces observed; 105-d obs, 8 torques (Gymnasium 1.4.0, MuJoCo 3.17.0)"
    }
    fn frame_skip(&self) -> usize {
        5
    }
    fn reward_threshold(&self) -> Option<f64> {
        Some(6000.0)
    }
    fn dims(&self) -> (usize, usize, usize) {
        (15, 14, 8)
    }
    fn ctrl_cost_weight(&self) -> f32 {
        0.5
    }
    fn reset_noise_scale(&self) -> f64 {
        0.1
    }
    fn qvel_noise(&self) -> QvelNoise {
        QvelNoise::Normal
    }
    fn skipped_qpos(&self) -> usize {
        2
    }
    fn contact_forces(&self) -> bool {
        true
    }
    /// A finite state and `0.2 ≤ z ≤ 1` (inclusive).
    fn is_healthy(&self, qpos: &[f64], qvel: &[f64]) -> bool {
        let finite = qpos.iter().chain(qvel).all(|s| s.is_finite());
        finite && 0.2 <= qpos[2] && qpos[2] <= 1.0
    }
    /// The contact cost is the float64 pairwise sum of the clipped `cfrc_ext` of every body,
    /// the world included, times 5e-4.
    fn reward(&self, x_velocity: f64, healthy: bool, ctrl_cost: f32, cfrc_ext: &[[f64; 6]]) -> f64 {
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
}
