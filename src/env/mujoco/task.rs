//! What distinguishes one locomotion task from another: the rules of its Gymnasium
//! `*_v5.py`, one file each (hopper.rs, walker2d.rs, half_cheetah.rs, ant.rs). The simulator
//! loop in `mod.rs` is the same for all of them and asks the task only through [`Rules`].

/// How `reset` perturbs the initial velocities (the positions are always `U(−s, s)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum QvelNoise {
    /// `qvel = qvel0 + U(−s, s)`.
    Uniform,
    /// `qvel = qvel0 + s · N(0, 1)`.
    Normal,
}

pub(super) trait Rules: Sync {
    fn id(&self) -> &'static str;
    /// The model Gymnasium 1.4.0 loads (a copy in `assets/mujoco/`, hash-checked by a test).
    fn xml(&self) -> &'static str;
    fn summary(&self) -> &'static str;
    fn frame_skip(&self) -> usize;
    fn reward_threshold(&self) -> Option<f64>;
    /// `(nq, nv, nu)` of Gymnasium's model.
    fn dims(&self) -> (usize, usize, usize);
    fn ctrl_cost_weight(&self) -> f32;
    fn reset_noise_scale(&self) -> f64;
    fn qvel_noise(&self) -> QvelNoise;
    /// Leading `qpos` entries left out of the observation (the x, or x and y, position).
    fn skipped_qpos(&self) -> usize {
        1
    }
    /// Observed velocities clipped to ±10.
    fn clip_qvel(&self) -> bool {
        false
    }
    /// The clipped contact forces of every body but the world are observed (Ant), and the
    /// forward velocity is the torso's (`xpos`) instead of `qpos[0]`'s.
    fn contact_forces(&self) -> bool {
        false
    }
    /// Gymnasium's `is_healthy`, with its strict or inclusive bounds.
    fn is_healthy(&self, qpos: &[f64], qvel: &[f64]) -> bool;
    /// An unhealthy state ends the episode (all but HalfCheetah).
    fn terminates(&self) -> bool {
        true
    }
    /// The reward, in NumPy's order of operations: the forward velocity, whether the state
    /// is healthy, the float32 control cost, and `cfrc_ext` (for a contact cost).
    fn reward(&self, x_velocity: f64, healthy: bool, ctrl_cost: f32, cfrc_ext: &[[f64; 6]]) -> f64;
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
