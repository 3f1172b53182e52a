//! Checkpoints: what is saved, in which format, and how it is written.
//!
//! Like Stable-Baselines3's `save()`, the decision is what is *excluded*: everything in
//! [`TrainState`] is saved, by one serialization, and restored by one assignment. Beside it
//! the trainer holds, deliberately unsaved: the command and event queues (they belong to
//! whoever drives the trainer now), the phase (checkpoints are only taken between updates),
//! the pause flags (a UI session's), the failure (a failed run is never checkpointed), the
//! session's clock, the checkpoint path and `render_every` (the caller's choices). The
//! environments and the networks are saved next to the state in their own formats (each
//! env's snapshot; burnpack for the model and Adam, with the NoisyLinear noise).
//!
//! Format (version 2): `PGAECKPT`, u32 version, u64 FNV-1a of the body, then three
//! length-prefixed parts: JSON `{state, envs, noise}`, model, optimizer. Version 1 (pgae
//! before the `TrainState` layout) is refused with a message that says so.

use super::{BiasTracker, Phase, RunConfig, Timings, TrainError, Trainer};
use crate::env::EnvSnapshot;
use crate::events::{CommandSender, EventQueue};
use crate::gae::PartialSchedule;
use crate::ppo::RolloutBuffer;
use crate::ppo::model::LayerNoise;
use crate::ppo::normalize::{ObsNormalizer, RewardNormalizer};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Everything a checkpoint saves besides the environments and the networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// The environment and the hyperparameters in effect (live changes included).
    pub run: super::RunConfig,
    pub iteration: u64,
    pub global_step: u64,
    pub episodes: u64,
    /// Returns of the last 100 episodes.
    pub returns: VecDeque<f64>,
    /// Return and length of each env's episode so far.
    pub ep_return: Vec<f64>,
    pub ep_len: Vec<usize>,
    /// Each env's sums of the raw reward terms so far in its episode (`terms` per env).
    #[serde(default)]
    pub ep_terms: Vec<f64>,
    /// Outcomes of the last 100 games (envs with a `win_loss` reward term).
    #[serde(default)]
    pub outcomes: VecDeque<crate::events::Outcome>,
    pub best_mean_return_last20: Option<f64>,
    /// Action sampling, minibatch shuffling and NoisyLinear noise.
    pub rng: ChaCha8Rng,
    /// The current (normalized) observation of every env.
    pub obs: Vec<f32>,
    pub obs_norm: ObsNormalizer,
    pub rew_norm: RewardNormalizer,
    /// The windows with their carried samples.
    pub buffer: RolloutBuffer,
    /// The ε rule with its state (`auto`'s current ε).
    #[serde(alias = "epsilon")]
    pub partial: PartialSchedule,
    /// Episodes in flight and recent per-position sums of B_t.
    pub bias: BiasTracker,
    /// Wall time of earlier sessions of this run.
    pub wall_s: f64,
    /// CPU time (all the process's threads) of earlier sessions of this run.
    #[serde(default)]
    pub cpu_s: f64,
    pub skipped: u64,
    /// Non-finite updates in a row (three stop the run).
    pub nan_streak: u32,
    /// Steps of env 0 (for `render_every`).
    pub env0_steps: u64,
    pub timings: Timings,
    /// Resumes that started fresh games (envs that cannot restore their state: microRTS)
    /// and what they dropped.
    #[serde(default)]
    pub fresh_games: FreshGames,
}

impl TrainState {
    /// A copy for a checkpoint that a resume over fresh games reads (microRTS): the buffer
    /// without its samples and the bias tracker without its episodes in flight, which such a
    /// resume drops anyway. The buffer is not cloned first (~100 MB of observations and masks
    /// for microRTS). Every field is named, so a new one must be decided here.
    fn for_fresh_games(&self) -> Self {
        let Self {
            run,
            iteration,
            global_step,
            episodes,
            returns,
            ep_return,
            ep_len,
            ep_terms,
            outcomes,
            best_mean_return_last20,
            rng,
            obs,
            obs_norm,
            rew_norm,
            buffer,
            partial,
            bias,
            wall_s,
            cpu_s,
            skipped,
            nan_streak,
            env0_steps,
            timings,
            fresh_games,
        } = self;
        let mut bias = bias.clone();
        bias.drop_episodes_in_flight();
        Self {
            run: run.clone(),
            iteration: *iteration,
            global_step: *global_step,
            episodes: *episodes,
            returns: returns.clone(),
            ep_return: ep_return.clone(),
            ep_len: ep_len.clone(),
            ep_terms: ep_terms.clone(),
            outcomes: outcomes.clone(),
            best_mean_return_last20: *best_mean_return_last20,
            rng: rng.clone(),
            obs: obs.clone(),
            obs_norm: obs_norm.clone(),
            rew_norm: rew_norm.clone(),
            buffer: buffer.without_samples(),
            partial: partial.clone(),
            bias,
            wall_s: *wall_s,
            cpu_s: *cpu_s,
            skipped: *skipped,
            nan_streak: *nan_streak,
            env0_steps: *env0_steps,
            timings: *timings,
            fresh_games: *fresh_games,
        }
    }

    /// Continues this state over freshly reset envs whose raw observations are `raw`: the
    /// episodes in progress are dropped (their returns, lengths, reward-normalizer returns,
    /// the bias tracker's records and the carried samples), counted in [`FreshGames`].
    /// Returns what this resume dropped.
    pub(super) fn start_fresh_games(&mut self, raw: Vec<f32>) -> FreshGames {
        let episodes = self.ep_len.iter().filter(|&&l| l > 0).count() as u64;
        let steps = self.buffer.carried() as u64;
        for env in 0..self.buffer.num_envs {
            let len = self.buffer.len[env];
            self.buffer.consume(env, len);
        }
        self.ep_return.fill(0.0);
        self.ep_len.fill(0);
        self.ep_terms.fill(0.0);
        self.rew_norm.returns.fill(0.0);
        self.bias.drop_episodes_in_flight();
        let mut obs = raw;
        self.obs_norm.apply(&mut obs);
        self.obs = obs;
        let now = FreshGames {
            resumes: 1,
            dropped_episodes: episodes,
            dropped_steps: steps,
        };
        self.fresh_games.resumes += 1;
        self.fresh_games.dropped_episodes += episodes;
        self.fresh_games.dropped_steps += steps;
        now
    }
}

/// What resuming with fresh games dropped, over the run's resumes (microRTS: the Java engine
/// exports no game state, so a resumed run restarts every game).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FreshGames {
    /// Resumes that restarted the games.
    pub resumes: u64,
    /// Episodes that were in progress when the run stopped (never finished, never counted
    /// as episodes).
    pub dropped_episodes: u64,
    /// Carried samples (collected, not yet trained on) of those episodes, dropped.
    pub dropped_steps: u64,
}

pub const CHECKPOINT_MAGIC: &[u8; 8] = b"PGAECKPT";
pub const CHECKPOINT_VERSION: u32 = 2;

#[derive(Serialize)]
struct SavedRef<'a> {
    state: &'a TrainState,
    envs: Vec<EnvSnapshot>,
    noise: &'a [LayerNoise],
    /// The gridnet's shape in words ([`crate::ppo::Agent::network`]); absent for the MLP.
    #[serde(skip_serializing_if = "Option::is_none")]
    network: Option<String>,
}

#[derive(Deserialize)]
struct Saved {
    state: TrainState,
    envs: Vec<EnvSnapshot>,
    noise: Vec<LayerNoise>,
    /// Absent in checkpoints of pgae before map-sized gridnets (every map padded to a
    /// multiple of 16).
    #[serde(default)]
    network: Option<String>,
}

/// Refuses a checkpoint whose gridnet is not the one this run builds (`want`, for a run on
/// `to_env`), naming both.
fn check_network(
    saved: &Saved,
    want: Option<String>,
    source: &str,
    to_env: &str,
) -> Result<(), TrainError> {
    match (&saved.network, want) {
        (Some(have), Some(want)) if *have != want => Err(TrainError::Checkpoint(format!(
            "{source} holds a policy of the {have} network (trained on {}); this run on {to_env} \
             needs the {want} network (a gridnet's depth follows its map): start from a run on \
             a map of the same size, or train from scratch",
            saved.state.run.env_id
        ))),
        _ => Ok(()),
    }
}

/// What loading an old checkpoint's gridnet into a map-sized one says when it fails.
fn old_network_hint(saved: &Saved, want: &Option<String>, err: String) -> String {
    match (&saved.network, want) {
        (None, Some(want)) => format!(
            "{err}: the checkpoint was written by a pgae whose gridnet padded every map to a \
             multiple of 16; this pgae builds the {want} network: evaluate or finish that run \
             with the pgae that started it, or train anew"
        ),
        _ => err,
    }
}

impl Trainer {
    /// Whether every env restores its game from a snapshot (not microRTS, whose engine
    /// exports no state: a resume starts fresh games).
    fn restores_games(&self) -> bool {
        self.envs.envs().iter().all(|e| e.restores_state())
    }

    /// Whether a checkpoint can be taken now (not in the middle of an update).
    pub fn can_checkpoint(&self) -> bool {
        !matches!(self.phase, Phase::Update(_))
    }

    /// Finishes a running update so that a checkpoint can be taken (used before Ctrl-C exits).
    pub fn finish_pending_update(&mut self) -> Result<(), TrainError> {
        while matches!(self.phase, Phase::Update(_)) {
            if self.update_step()? {
                self.finish_update();
            }
        }
        Ok(())
    }

    /// The whole training state as bytes (see the module's documentation for the format).
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>, TrainError> {
        if !self.can_checkpoint() {
            return Err(TrainError::Checkpoint(
                "cannot checkpoint in the middle of an update".into(),
            ));
        }
        // A resume that restarts the games drops what is in flight (the carried samples, the
        // episodes' bias records): not saved. A microRTS checkpoint holds the networks and
        // Adam (~3 MB) instead of ~100 MB of observations and action masks.
        let mut state = if self.restores_games() {
            self.state.clone()
        } else {
            self.state.for_fresh_games()
        };
        state.wall_s = self.wall_s();
        state.cpu_s = self.cpu_s();
        let saved = SavedRef {
            state: &state,
            envs: self.envs.envs().iter().map(|e| e.snapshot()).collect(),
            noise: &self.agent.noise,
            network: self.agent.network(),
        };
        let json = serde_json::to_vec(&saved).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
        let (model, optim) = self.agent.to_bytes().map_err(TrainError::Checkpoint)?;
        let mut body = Vec::with_capacity(json.len() + model.len() + optim.len() + 24);
        for part in [&json, &model, &optim] {
            body.extend_from_slice(&(part.len() as u64).to_le_bytes());
            body.extend_from_slice(part);
        }
        let mut out = Vec::with_capacity(body.len() + 20);
        out.extend_from_slice(CHECKPOINT_MAGIC);
        out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
        out.extend_from_slice(&fnv1a(&body).to_le_bytes());
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Rebuilds a trainer from [`Trainer::checkpoint_bytes`]. A truncated, corrupted, foreign
    /// or older file is an error that says so.
    pub fn from_checkpoint(
        bytes: &[u8],
        commands: CommandSender,
        events: EventQueue,
    ) -> Result<Self, TrainError> {
        Self::load_checkpoint(bytes, commands, events, true)
    }

    /// The trained policy of a checkpoint (networks, noise, observation statistics) over
    /// freshly reset environments: what evaluation needs, also for environments that cannot
    /// restore their state (microRTS). Training on from it would not continue the run.
    pub fn policy_from_checkpoint(bytes: &[u8]) -> Result<Self, TrainError> {
        Self::load_checkpoint(bytes, CommandSender::default(), EventQueue::new(64), false)
    }

    /// Starts this new run from the trained policy of another run's checkpoint (a curriculum:
    /// first one opponent, then another; fine-tuning on a variant of the task). Taken from the
    /// checkpoint: the networks, their Adam state, the NoisyLinear noise and the statistics of
    /// the observation and reward normalizers. Kept from this run: its hyperparameters (the
    /// learning-rate schedule starts again from `learning_rate`), environments, seed,
    /// counters, buffer and bias measurements. As Stable-Baselines3's `PPO.load(path,
    /// env=new_env)` followed by `learn()`. The observation and action spaces and the
    /// network's fields (`hidden`, `layers`, `noisy`) and `norm_obs` must be the checkpoint's; anything else
    /// is refused with what differs. Only before the first step.
    pub fn warm_start(&mut self, bytes: &[u8], source: &str) -> Result<(), TrainError> {
        if self.state.global_step > 0 || self.state.iteration > 0 {
            return Err(TrainError::Checkpoint(
                "a policy can only be loaded into a run before its first step".into(),
            ));
        }
        let (saved, model, optim) = parse_checkpoint(bytes)?;
        let want = self.agent.network();
        check_network(&saved, want.clone(), source, &self.state.run.env_id)?;
        let (from, to) = (&saved.state.run, &self.state.run);
        let (b, nb) = (&saved.state.buffer, &self.state.buffer);
        let mut differs = Vec::new();
        for (what, a, c) in [
            ("observation size", b.obs_dim, nb.obs_dim),
            ("action size", b.act_dim, nb.act_dim),
            ("action mask size", b.mask_dim, nb.mask_dim),
        ] {
            if a != c {
                differs.push(format!("{what} {a} vs {c}"));
            }
        }
        if from.ppo.norm_obs != to.ppo.norm_obs {
            differs.push(format!(
                "norm_obs {} vs {}",
                from.ppo.norm_obs, to.ppo.norm_obs
            ));
        }
        if nb.mask_dim == 0 {
            for (what, a, c) in [
                ("hidden", from.ppo.hidden, to.ppo.hidden),
                ("layers", from.ppo.layers, to.ppo.layers),
                ("noisy", from.ppo.noisy as usize, to.ppo.noisy as usize),
            ] {
                if a != c {
                    differs.push(format!("{what} {a} vs {c}"));
                }
            }
        }
        let mismatch = |why: String| {
            TrainError::Checkpoint(format!(
                "{source} holds a policy for {} that does not fit this run on {} ({why}): \
                 start from a run with the same spaces and network fields, or train from scratch",
                from.env_id, to.env_id
            ))
        };
        if !differs.is_empty() {
            return Err(mismatch(differs.join(", ")));
        }
        self.agent
            .load_bytes(model, optim)
            .map_err(|e| mismatch(old_network_hint(&saved, &want, e)))?;
        self.agent.noise = saved.noise;
        let s = &mut self.state;
        // The normalizers keep their statistics; this run's current observations are
        // normalized again with them (what the policy was trained on).
        s.obs_norm.stats = saved.state.obs_norm.stats;
        s.rew_norm.stats = saved.state.rew_norm.stats;
        let mut obs = self.envs.obs().to_vec();
        s.obs_norm.apply(&mut obs);
        s.obs = obs;
        s.run.init_from = Some(super::InitFrom {
            source: source.to_string(),
            env_id: from.env_id.clone(),
            global_step: saved.state.global_step,
        });
        Ok(())
    }

    /// The run configuration a checkpoint holds (to show or check before loading it).
    pub fn checkpoint_run_config(bytes: &[u8]) -> Result<RunConfig, TrainError> {
        Ok(parse_checkpoint(bytes)?.0.state.run)
    }

    fn load_checkpoint(
        bytes: &[u8],
        commands: CommandSender,
        events: EventQueue,
        restore_envs: bool,
    ) -> Result<Self, TrainError> {
        let bad = |m: &str| TrainError::Checkpoint(m.to_string());
        let (saved, model, optim) = parse_checkpoint(bytes)?;
        let mut run = saved.state.run.clone();
        if !restore_envs {
            // One env is enough to build the networks (their shapes do not depend on N).
            run.ppo = run.ppo.with(&crate::ppo::PpoOverrides {
                num_envs: Some(1),
                num_minibatches: Some(1),
                ..Default::default()
            });
        }
        // The configuration inside is untrusted too: networks much larger than the weights the
        // file holds would be allocated (and Adam's state beside them) before the weights
        // failed to load. Refused first, from the sizes alone.
        let b = &saved.state.buffer;
        // (The MLP's size; a gridnet's does not follow hidden and layers, and older gridnet
        // checkpoints do not say they are one.)
        let mlp = saved.network.is_none() && !run.env_id.starts_with("MicroRTS-");
        let (_, nets) = run.ppo.memory_estimate(b.obs_dim, b.act_dim, 0, mlp);
        // memory_estimate counts weights, gradients, Adam's two moments and the acting copy.
        let weights = nets / 5.0;
        if (model.len() as f64) < 0.5 * weights {
            return Err(bad(&format!(
                "its configuration (hidden = {}, layers = {}) needs ≈ {:.1} MB of weights but \
                 the file holds {} bytes of them: a corrupt or edited checkpoint, refused \
                 before building its networks",
                run.ppo.hidden,
                run.ppo.layers,
                weights / 1e6,
                model.len()
            )));
        }
        let mut t = Trainer::with_queues(run, commands, events)?;
        let b = &saved.state.buffer;
        if b.obs_dim != t.state.buffer.obs_dim
            || (restore_envs
                && (b.num_envs != t.state.buffer.num_envs
                    || saved.envs.len() != t.envs.envs().len()))
        {
            return Err(bad("the saved buffer does not fit the environment"));
        }
        let want = t.agent.network();
        check_network(
            &saved,
            want.clone(),
            "the checkpoint",
            &saved.state.run.env_id,
        )?;
        t.agent
            .load_bytes(model, optim)
            .map_err(|e| TrainError::Checkpoint(old_network_hint(&saved, &want, e)))?;
        t.agent.noise = saved.noise;
        if !restore_envs {
            t.state.obs_norm = saved.state.obs_norm;
            t.state.iteration = saved.state.iteration;
            t.state.global_step = saved.state.global_step;
            return Ok(t);
        }
        if t.restores_games() {
            for (env, snap) in t.envs.envs_mut().iter_mut().zip(&saved.envs) {
                env.restore(snap)?;
            }
            t.state = saved.state;
        } else {
            // Fresh games (the envs of `t` were just reset): everything of the run continues
            // except the episodes in progress, which are dropped with their carried samples.
            // The saved buffer holds no samples (see `checkpoint_bytes`); `t`'s new, empty one
            // of the same shape takes the next window.
            let raw = t.envs.obs().to_vec();
            let fresh = std::mem::replace(&mut t.state, saved.state);
            t.resumed_fresh = Some(t.state.start_fresh_games(raw));
            t.state.buffer = fresh.buffer;
        }
        t.started = web_time::Instant::now();
        t.started_cpu = super::process_cpu_s();
        let buf = &t.state.buffer;
        t.boundary = buf.len.iter().all(|&l| l < buf.horizon);
        Ok(t)
    }
}

/// A checkpoint's header checked and its three parts split: the saved state, the model's
/// and the optimizer's bytes.
fn parse_checkpoint(bytes: &[u8]) -> Result<(Saved, &[u8], &[u8]), TrainError> {
    let bad = |m: &str| TrainError::Checkpoint(m.to_string());
    if bytes.len() < 20 || &bytes[..8] != CHECKPOINT_MAGIC {
        return Err(bad("not a pgae checkpoint (wrong magic bytes)"));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version == 1 {
        return Err(bad(
            "format version 1 was written by an earlier pgae (before one saved TrainState); \
                 this pgae reads version 2: finish that run with the pgae that started it, or start a new run",
        ));
    }
    if version != CHECKPOINT_VERSION {
        return Err(TrainError::Checkpoint(format!(
            "checkpoint format version {version}, this pgae reads version {CHECKPOINT_VERSION}"
        )));
    }
    let sum = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let body = &bytes[20..];
    if fnv1a(body) != sum {
        return Err(bad(
            "checksum mismatch: the file is truncated or corrupted; use an earlier checkpoint or start a new run",
        ));
    }
    let mut parts = Vec::new();
    let mut at = 0usize;
    for _ in 0..3 {
        let len = body.get(at..at + 8).ok_or_else(|| bad("truncated"))?;
        // A length is checked against the bytes that are there before anything is sliced or
        // allocated: a crafted 2⁶⁰ is "truncated", not an overflow or an allocation.
        let len = usize::try_from(u64::from_le_bytes(len.try_into().unwrap()))
            .ok()
            .filter(|&l| l <= body.len() - at - 8)
            .ok_or_else(|| bad("truncated (a part's length runs past the end of the file)"))?;
        at += 8;
        parts.push(&body[at..at + len]);
        at += len;
    }
    let saved: Saved = serde_json::from_slice(parts[0])
        .map_err(|e| TrainError::Checkpoint(format!("state: {e}")))?;
    Ok((saved, parts[1], parts[2]))
}

fn fnv1a(data: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in data {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// crash never leaves a half-written file under `path`. If writing fails (a full disk, say)
/// the temporary file is removed and the previous file at `path` stays as it was.
#[cfg(not(target_arch = "wasm32"))]
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    let r = write();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}
