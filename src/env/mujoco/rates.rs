//! The bench helpers: the env's steps/s beside bare `mj_step` × frame_skip on one thread, and
//! the vectorized env's pool beside both cores' bare physics running at once.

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
    let acts = controls(&e);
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

/// The 64 fixed controls [`step_rates`] cycles through.
fn controls(e: &MujocoEnv) -> Vec<Vec<f32>> {
    use crate::env::Env;
    match &e.spec().action_space {
        crate::env::Space::Box { low, high } => (0..64)
            .map(|t| {
                let f = ((t * 7919) % 97) as f32 / 97.0;
                low.iter().zip(high).map(|(l, h)| l + (h - l) * f).collect()
            })
            .collect(),
        _ => unreachable!("MuJoCo tasks have Box actions"),
    }
}

/// The vectorized env on rayon's pool against the machine's physics limit, both on `threads`
/// threads: `(pool, bare)` steps/s over `rounds` alternating rounds of `steps` steps each.
/// `pool` is `VecEnv` with `n` envs on a rayon pool of `threads` threads; `bare` is `threads`
/// OS threads running at the same time, each stepping `n / threads` envs of its own as bare
/// `mj_step` × frame_skip with the same controls and the episode restarts its env loop had
/// (recorded before the timed part, as in [`step_rates`]): what both cores' physics alone do
/// when they share the machine, so the ratio is the pool's overhead, not the cost of running
/// two cores at once.
pub fn pool_rates(
    task: Task,
    n: usize,
    threads: usize,
    steps: usize,
    rounds: usize,
) -> Result<(f64, f64), EnvError> {
    use crate::env::{Action, Env, Parallelism, VecEnv};
    use std::sync::Barrier;
    use std::time::Instant;
    assert!(
        threads >= 1 && n.is_multiple_of(threads),
        "n must split evenly over the threads"
    );
    let iters = steps / n;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| EnvError::Backend {
            env: task.id().into(),
            reason: format!("thread pool: {e}"),
        })?;
    let mut v = VecEnv::make(task.id(), n, Parallelism::Threads)?;
    let ctl = controls(&MujocoEnv::new(task)?);
    // Env i's control at step t is ctl[(i + t) % 64], in the pool and bare alike.
    let acts: Vec<Vec<f32>> = (0..64)
        .map(|t| (0..n).flat_map(|i| ctl[(i + t) % 64].clone()).collect())
        .collect();
    let per = n / threads;
    let (mut pool_t, mut bare_t) = (0.0, 0.0);
    for _ in 0..rounds {
        v.reset(Some(0))?;
        let t0 = Instant::now();
        pool.install(|| -> Result<(), EnvError> {
            for t in 0..iters {
                std::hint::black_box(v.step(&acts[t % 64], None)?.reward[0]);
            }
            Ok(())
        })?;
        pool_t += t0.elapsed().as_secs_f64();
        let barrier = Barrier::new(threads);
        let elapsed: Vec<Result<f64, EnvError>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads)
                .map(|th| {
                    let (barrier, ctl) = (&barrier, &ctl);
                    s.spawn(move || -> Result<f64, EnvError> {
                        let mut envs = (0..per)
                            .map(|_| MujocoEnv::new(task))
                            .collect::<Result<Vec<_>, _>>()?;
                        let mut obs = vec![0.0; envs[0].spec().observation_space.flat_dim()];
                        let mut resets = vec![vec![false; iters]; per];
                        for (j, e) in envs.iter_mut().enumerate() {
                            e.reset(Some((th * per + j) as u64), &mut obs)?;
                            for (t, r) in resets[j].iter_mut().enumerate() {
                                let a = &ctl[(th * per + j + t) % 64];
                                if e.step(Action::Continuous(a), &mut obs)?.terminated {
                                    *r = true;
                                    e.reset(None, &mut obs)?;
                                }
                            }
                            e.reset(Some((th * per + j) as u64), &mut obs)?;
                        }
                        let skip = task.frame_skip();
                        barrier.wait();
                        let t0 = Instant::now();
                        for t in 0..iters {
                            for (j, e) in envs.iter_mut().enumerate() {
                                let d = e.data_mut();
                                let a = &ctl[(th * per + j + t) % 64];
                                for (c, a) in d.ctrl_mut().iter_mut().zip(a) {
                                    *c = *a as f64;
                                }
                                for _ in 0..skip {
                                    d.step();
                                }
                                if resets[j][t] {
                                    e.reset(None, &mut obs)?;
                                }
                            }
                        }
                        Ok(t0.elapsed().as_secs_f64())
                    })
                })
                .collect();
            hs.into_iter()
                .map(|h| h.join().expect("a bench thread panicked"))
                .collect()
        });
        let mut slowest: f64 = 0.0;
        for e in elapsed {
            slowest = slowest.max(e?);
        }
        bare_t += slowest;
    }
    let total = (rounds * iters * n) as f64;
    Ok((total / pool_t, total / bare_t))
}
