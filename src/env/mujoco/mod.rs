//! Gymnasium 1.4.0's MuJoCo locomotion tasks, Hopper-v5, Walker2d-v5, HalfCheetah-v5 and Ant-v5,
//! on MuJoCo 3.17.0 through `mujoco-rs` (feature `mujoco`, native only).
//!
//! Ports of `gymnasium/envs/mujoco/{hopper,walker2d,half_cheetah,ant}_v5.py` with their default
//! keyword arguments, read line by line:
//!
//! * `step`: `ctrl = action` (MuJoCo clamps it to `ctrlrange`), `mj_step` × `frame_skip`, then
//!   `mj_rnePostConstraint` (it fills `cfrc_ext`, which Ant observes and pays for).
//! * forward velocity: `(x_after − x_before) / dt` of `qpos[0]` (Ant: of the torso's `xpos`,
//!   which after `mj_step` is the position computed at the start of the last substep; the port
//!   keeps that value between steps exactly as Gymnasium reads it).
//! * costs with NumPy's types: the action is float32, so `w · Σ a²` is a float32 product of a
//!   float32 pairwise sum (NEP 50: the Python float weight is cast to float32); Ant's contact
//!   cost is the float64 pairwise sum of the clipped `cfrc_ext` of every body, world included.
//! * health: Hopper `−100 < state[2:] < 100`, `0.7 < z`, `|angle| < 0.2` (all strict);
//!   Walker2d `0.8 < z < 2`, `−1 < angle < 1`; Ant `0.2 ≤ z ≤ 1` (inclusive) and a finite state;
//!   HalfCheetah never terminates. Every task is truncated at 1000 steps by [`crate::env::make`].
//! * reset: `mj_resetData`, `qpos = qpos0 + U(−s, s)`, `qvel = U(−s, s)` (Hopper, Walker2d) or
//!   `s · N(0, 1)` (HalfCheetah, Ant) from NumPy's PCG64 generator, then `mj_forward`.
//!
//! The tests replay episodes recorded from Gymnasium (`tests/golden/mujoco.json`) and require
//! identical float64 observations and rewards.

mod ant;
mod half_cheetah;
mod hopper;
mod numpy;
mod pose;
mod rates;
mod task;
mod walker2d;

use crate::env::classic::Seeding;
use crate::env::{
    Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition, check_action,
};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_data::MjtState;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use task::{QvelNoise, Rules, np_clip};

pub use numpy::pairwise_sum;
pub use rates::{pool_rates, step_rates};

/// The four tasks of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Task {
    Hopper,
    Walker2d,
    HalfCheetah,
    Ant,
}

impl Task {
    pub const ALL: [Task; 4] = [Task::Hopper, Task::Walker2d, Task::HalfCheetah, Task::Ant];

    /// The task's rules (its `*_v5.py`), one file each.
    fn rules(self) -> &'static Rules {
        match self {
            Task::Hopper => &hopper::HOPPER,
            Task::Walker2d => &walker2d::WALKER2D,
            Task::HalfCheetah => &half_cheetah::HALF_CHEETAH,
            Task::Ant => &ant::ANT,
        }
    }

    pub fn id(self) -> &'static str {
        self.rules().id
    }

    /// The model Gymnasium 1.4.0 loads (copies in `assets/mujoco/`, hash-checked by a test).
    pub fn xml(self) -> &'static str {
        self.rules().xml
    }

    pub fn frame_skip(self) -> usize {
        self.rules().frame_skip
    }

    fn summary(self) -> &'static str {
        self.rules().summary
    }
}

/// The simulator of one task.
pub struct MujocoEnv {
    task: Task,
    spec: EnvSpec,
    data: MjData<Arc<MjModel>>,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    frame_skip: usize,
    obs64: Vec<f64>,
    /// Ant: the torso's `xpos[:2]` as the next `step` will read it before simulating.
    xy_before: [f64; 2],
    seeding: Seeding,
    is_reset: bool,
    geom_names: Vec<String>,
}

fn backend(task: Task, reason: impl std::fmt::Display) -> EnvError {
    EnvError::Backend {
        env: task.id().to_string(),
        reason: reason.to_string(),
    }
}

/// Sends MuJoCo's messages (the XML compiler's warnings, e.g. Walker2d's deprecated
/// `settotalmass`) to the `log` crate, which `tracing` picks up (the CLI writes it to stderr),
/// instead of MuJoCo printing them on stdout and into `MUJOCO_LOG.TXT`. Done once, before the
/// first model loads.
fn route_mujoco_messages() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: every use of MuJoCo in pgae goes through a model loaded after this Once has
    // completed, so no other thread uses MuJoCo while the hook is installed.
    ONCE.call_once(|| unsafe { mujoco_rs::logging::install_logging_hook() });
}

impl MujocoEnv {
    /// The task on Gymnasium's model (embedded in the binary).
    pub fn new(task: Task) -> Result<Self, EnvError> {
        route_mujoco_messages();
        let model = MjModel::from_xml_string(task.xml())
            .map_err(|e| backend(task, format!("the built-in model does not load: {e}")))?;
        Self::with_model(task, model)
    }

    /// The task on a model file of your own (same joints and actuators as Gymnasium's). A file
    /// that does not load gives MuJoCo's error text.
    pub fn from_xml_path(task: Task, path: &Path) -> Result<Self, EnvError> {
        if !path.is_file() {
            return Err(backend(
                task,
                format!("model file {} does not exist", path.display()),
            ));
        }
        route_mujoco_messages();
        let model = MjModel::from_xml(path)
            .map_err(|e| backend(task, format!("model {} does not load: {e}", path.display())))?;
        Self::with_model(task, model)
    }

    fn with_model(task: Task, model: MjModel) -> Result<Self, EnvError> {
        let m = model.ffi();
        let (nq, nv, nu, nbody) = (
            m.nq as usize,
            m.nv as usize,
            m.nu as usize,
            m.nbody as usize,
        );
        let rules = task.rules();
        let want = rules.dims;
        if (nq, nv, nu) != want {
            return Err(backend(
                task,
                format!(
                    "model has nq={nq}, nv={nv}, nu={nu}; {} needs nq={}, nv={}, nu={}",
                    task.id(),
                    want.0,
                    want.1,
                    want.2
                ),
            ));
        }
        let frame_skip = rules.frame_skip;
        let dt = m.opt.timestep * frame_skip as f64;
        let obs_dim = nq + nv - rules.skipped_qpos
            + if rules.contact_forces {
                6 * (nbody - 1)
            } else {
                0
            };
        let ctrlrange = model.actuator_ctrlrange();
        let low: Vec<f32> = ctrlrange.iter().map(|r| r[0] as f32).collect();
        let high: Vec<f32> = ctrlrange.iter().map(|r| r[1] as f32).collect();
        let geom_names = (0..m.ngeom as usize)
            .map(|g| {
                model
                    .id_to_name(mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_GEOM, g)
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("geom{g}"))
            })
            .collect();
        let model = Arc::new(model);
        let data = MjData::try_new(model.clone()).map_err(|e| backend(task, e))?;
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        Ok(Self {
            task,
            spec: EnvSpec {
                id: task.id().to_string(),
                observation_space: Space::Box {
                    low: vec![f32::NEG_INFINITY; obs_dim],
                    high: vec![f32::INFINITY; obs_dim],
                },
                action_space: Space::Box { low, high },
                dt,
                max_episode_steps: Some(1000),
                reward_threshold: rules.reward_threshold,
                grid: None,
            },
            data,
            init_qpos,
            init_qvel,
            frame_skip,
            obs64: vec![0.0; obs_dim],
            xy_before: [0.0; 2],
            seeding: Seeding::default(),
            is_reset: false,
            geom_names,
        })
    }

    pub fn task(&self) -> Task {
        self.task
    }

    /// The last observation in float64, exactly as Gymnasium returns it (the [`Env`] interface
    /// hands out its float32 rounding).
    pub fn obs_f64(&self) -> &[f64] {
        &self.obs64
    }

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Raw simulator access (benchmarks compare against bare `mj_step`).
    pub fn data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }

    /// Gymnasium's `set_state(qpos, qvel)`: writes them and runs `mj_forward`.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError> {
        if qpos.len() != self.init_qpos.len() || qvel.len() != self.init_qvel.len() {
            return Err(backend(
                self.task,
                format!(
                    "set_state needs {} qpos and {} qvel values, got {} and {}",
                    self.init_qpos.len(),
                    self.init_qvel.len(),
                    qpos.len(),
                    qvel.len()
                ),
            ));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.after_physics();
        self.is_reset = true;
        Ok(())
    }

    fn torso_xy(&self) -> [f64; 2] {
        let p = self.data.xpos()[1];
        [p[0], p[1]]
    }

    /// Recomputes the observation from the simulator state.
    fn after_physics(&mut self) {
        let rules = self.task.rules();
        let skip = rules.skipped_qpos;
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let nq = qpos.len();
        let o = &mut self.obs64;
        o[..nq - skip].copy_from_slice(&qpos[skip..]);
        let v = &mut o[nq - skip..nq - skip + qvel.len()];
        if rules.clip_qvel {
            for (d, s) in v.iter_mut().zip(qvel) {
                *d = np_clip(*s, -10.0, 10.0);
            }
        } else {
            v.copy_from_slice(qvel);
        }
        if rules.contact_forces {
            let base = nq - skip + qvel.len();
            let cfrc = self.data.cfrc_ext();
            for (b, f) in cfrc.iter().enumerate().skip(1) {
                for k in 0..6 {
                    o[base + 6 * (b - 1) + k] = np_clip(f[k], -1.0, 1.0);
                }
            }
            self.xy_before = self.torso_xy();
        }
    }

    fn is_healthy(&self) -> bool {
        (self.task.rules().is_healthy)(self.data.qpos(), self.data.qvel())
    }

    /// The forward position whose change is the velocity: the torso's x for tasks that
    /// observe contact forces (Ant, as Gymnasium reads `xpos`), else `qpos[0]`.
    fn forward_x(&self, before: bool) -> f64 {
        match (self.task.rules().contact_forces, before) {
            (true, true) => self.xy_before[0],
            (true, false) => self.torso_xy()[0],
            (false, _) => self.data.qpos()[0],
        }
    }
}

/// The state that `snapshot`/`restore` carry: MuJoCo's integration state.
const STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;

impl Env for MujocoEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.seeding.reseed(seed);
        self.data.reset();
        let rules = self.task.rules();
        let s = rules.reset_noise_scale;
        let rng = &mut self.seeding.rng;
        let qpos: Vec<f64> = self
            .init_qpos
            .iter()
            .map(|q| q + rng.uniform(-s, s))
            .collect();
        let qvel: Vec<f64> = match rules.qvel_noise {
            QvelNoise::Uniform => self
                .init_qvel
                .iter()
                .map(|q| q + rng.uniform(-s, s))
                .collect(),
            QvelNoise::Normal => self
                .init_qvel
                .iter()
                .map(|q| q + s * rng.standard_normal())
                .collect(),
        };
        self.set_state(&qpos, &qvel)?;
        write_f32(&self.obs64, obs);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        check_action(&self.spec, &action)?;
        if !self.is_reset {
            return Err(EnvError::NotReset {
                env: self.spec.id.clone(),
            });
        }
        let Action::Continuous(a) = action else {
            unreachable!("check_action admits only Box actions here")
        };
        for (c, x) in self.data.ctrl_mut().iter_mut().zip(a) {
            *c = *x as f64;
        }
        let before = self.forward_x(true);
        for _ in 0..self.frame_skip {
            self.data.step();
        }
        self.data.rne_post_constraint();
        let after = self.forward_x(false);
        let x_velocity = (after - before) / self.spec.dt;
        self.after_physics();

        // float32, as NumPy computes `w * np.sum(np.square(action))` for a float32 action.
        let squares: Vec<f32> = a.iter().map(|x| x * x).collect();
        let rules = self.task.rules();
        let ctrl_cost = rules.ctrl_cost_weight * pairwise_sum(&squares);
        let healthy = self.is_healthy();
        let reward = (rules.reward)(x_velocity, healthy, ctrl_cost, self.data.cfrc_ext());
        let terminated = rules.terminates && !healthy;
        write_f32(&self.obs64, obs);
        Ok(Transition {
            reward,
            terminated,
            truncated: false,
        })
    }

    fn render_state(&self) -> Option<RenderState> {
        Some(RenderState::Bodies(self.geoms()))
    }

    fn snapshot(&self) -> EnvSnapshot {
        let mut state = if self.is_reset {
            self.data.state(STATE_SPEC).to_vec()
        } else {
            vec![]
        };
        if self.is_reset {
            // The observation too: Ant's contact forces in it were computed inside the last
            // substep and cannot be recomputed from the integration state.
            state.extend_from_slice(&self.xy_before);
            state.extend_from_slice(&self.obs64);
        }
        EnvSnapshot {
            state,
            extra: vec![],
            rng: self.seeding.rng.to_words(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        self.seeding.rng = crate::env::np_random::Pcg64::from_words(s.rng);
        if s.state.is_empty() {
            self.is_reset = false;
            return Ok(());
        }
        let n = self.data.model().state_size(STATE_SPEC);
        let want = n + 2 + self.obs64.len();
        if s.state.len() != want {
            return Err(EnvError::BadSnapshot {
                env: self.spec.id.clone(),
                reason: format!("expected {want} state values, got {}", s.state.len()),
            });
        }
        self.data
            .set_state(&s.state[..n], STATE_SPEC)
            .map_err(|e| backend(self.task, e))?;
        // Derived quantities (poses, contact forces) for the observation and drawing; the
        // integration state itself is not changed by mj_forward.
        self.data.forward();
        self.data.rne_post_constraint();
        self.data
            .set_state(&s.state[..n], STATE_SPEC)
            .map_err(|e| backend(self.task, e))?;
        self.xy_before = [s.state[n], s.state[n + 1]];
        self.obs64.copy_from_slice(&s.state[n + 2..]);
        self.is_reset = true;
        Ok(())
    }
}

fn write_f32(src: &[f64], dst: &mut [f32]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s as f32;
    }
}

pub(crate) fn entries() -> Vec<super::EnvEntry> {
    fn build(task: Task) -> Result<Box<dyn Env>, EnvError> {
        Ok(Box::new(MujocoEnv::new(task)?))
    }
    vec![
        super::EnvEntry {
            id: Task::Hopper.id(),
            summary: Task::Hopper.summary(),
            build: || build(Task::Hopper),
            native_only: true,
        },
        super::EnvEntry {
            id: Task::Walker2d.id(),
            summary: Task::Walker2d.summary(),
            build: || build(Task::Walker2d),
            native_only: true,
        },
        super::EnvEntry {
            id: Task::HalfCheetah.id(),
            summary: Task::HalfCheetah.summary(),
            build: || build(Task::HalfCheetah),
            native_only: true,
        },
        super::EnvEntry {
            id: Task::Ant.id(),
            summary: Task::Ant.summary(),
            build: || build(Task::Ant),
            native_only: true,
        },
    ]
}
