//! What distinguishes one locomotion task from another: the rules of its Gymnasium
//! `*_v5.py`, one file each (hopper.rs, walker2d.rs, half_cheetah.rs, ant.rs). The simulator
//! loop in `mod.rs` is the same for all of them and asks the task only through its [`Rules`]:
//! a table of constants and two functions.

/// How `reset` perturbs the initial velocities (the positions are always `U(−s, s)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum QvelNoise {
    /// `qvel = qvel0 + U(−s, s)`.
    Uniform,
    /// `qvel = qvel0 + s · N(0, 1)`.
    Normal,
}

/// One task's parameters and the two functions that really differ (health and reward), as
/// its Gymnasium `*_v5.py` has them with default arguments.
pub(super) struct Rules {
    pub id: &'static str,
    /// The model Gymnasium 1.4.0 loads (a copy in `assets/mujoco/`, hash-checked by a test).
    pub xml: &'static str,
    pub summary: &'static str,
    pub frame_skip: usize,
    pub reward_threshold: Option<f64>,
    /// `(nq, nv, nu)` of Gymnasium's model.
    pub dims: (usize, usize, usize),
    pub ctrl_cost_weight: f32,
    pub reset_noise_scale: f64,
    pub qvel_noise: QvelNoise,
    /// Leading `qpos` entries left out of the observation (the x, or x and y, position).
    pub skipped_qpos: usize,
    /// Observed velocities clipped to ±10.
    pub clip_qvel: bool,
    /// The clipped contact forces of every body but the world are observed (Ant), and the
    /// forward velocity is the torso's (`xpos`) instead of `qpos[0]`'s.
    pub contact_forces: bool,
    /// An unhealthy state ends the episode (all but HalfCheetah).
    pub terminates: bool,
    /// Gymnasium's `is_healthy(qpos, qvel)`, with its strict or inclusive bounds.
    pub is_healthy: fn(&[f64], &[f64]) -> bool,
    /// The reward, in NumPy's order of operations, from the forward velocity, whether the
    /// state is healthy, the float32 control cost, and `cfrc_ext` (for a contact cost).
    pub reward: fn(f64, bool, f32, &[[f64; 6]]) -> f64,
}

/// `(x_velocity + healthy_reward) − ctrl_cost`: Hopper's and Walker2d's reward.
pub(super) fn forward_and_healthy(
    x_velocity: f64,
    healthy: bool,
    ctrl_cost: f32,
    _: &[[f64; 6]],
) -> f64 {
    (x_velocity + healthy_reward(healthy)) - ctrl_cost as f64
}

/// `np.clip(x, lo, hi)` (NaN stays NaN).
pub(super) fn np_clip(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// 1 when healthy, else 0 (Gymnasium's `healthy_reward` with its default weight 1).
pub(super) fn healthy_reward(healthy: bool) -> f64 {
    if healthy { 1.0 } else { 0.0 }
}
