//! The bench helper: the env's steps/s beside bare `mj_step` × frame_skip on one thread.

use super::{MujocoEnv, Task};
use crate::env::EnvError;

/// Steps per second of `task` on one thread, through the env and as bare `mj_step` ×
/// frame_skip on the same model with the same controls and the same episode restarts (the
/// env's `rounds` passes of `steps` steps alternate with the bare ones): `(env, bare)`. The
/// controls cycle through 64 fixed actions spread over the action box.
pub fn step_rates(task: Task, steps: usize, rounds: usize) -> Result<(f64, f64), EnvError> {
    use crate::env::{Action, Env};
    use std::time::Instant;
    let mut e = MujocoEnv::new(task)?;
    let mut obs = vec![0.0; e.spec().observation_space.flat_dim()];
    let acts: Vec<Vec<f32>> = match &e.spec().action_space {
        crate::env::Space::Box { low, high } => (0..64)
            .map(|t| {
                let f = ((t * 7919) % 97) as f32 / 97.0;
                low.iter().zip(high).map(|(l, h)| l + (h - l) * f).collect()
            })
            .collect(),
        _ => unreachable!("MuJoCo tasks have Box actions"),
    };
    let (mut env_t, mut raw_t) = (0.0, 0.0);
    for _ in 0..rounds {
        e.reset(Some(0), &mut obs)?;
        let mut resets = vec![false; steps];
        let t0 = Instant::now();
        for (t, reset) in resets.iter_mut().enumerate() {
            if e.step(Action::Continuous(&acts[t % 64]), &mut obs)?
                .terminated
            {
                *reset = true;
                e.reset(None, &mut obs)?;
            }
        }
        env_t += t0.elapsed().as_secs_f64();
        e.reset(Some(0), &mut obs)?;
        let skip = task.frame_skip();
        let t0 = Instant::now();
        for (t, reset) in resets.iter().enumerate() {
            let d = e.data_mut();
            for (c, a) in d.ctrl_mut().iter_mut().zip(&acts[t % 64]) {
                *c = *a as f64;
            }
            for _ in 0..skip {
                d.step();
            }
            // The same episodes: restart where the env loop did.
            if *reset {
                e.reset(None, &mut obs)?;
            }
        }
        raw_t += t0.elapsed().as_secs_f64();
    }
    let n = (rounds * steps) as f64;
    Ok((n / env_t, n / raw_t))
}
