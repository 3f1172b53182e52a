//! [`MicroRtsVecEnv`]: N games stepped together through the engine's shared-memory gridnet
//! client over JNI (zero-copy buffers, decoded into gym-microrts' encoding).

use super::*;
use crate::env::EnvError;
use jni::objects::{JBooleanArray, JDoubleArray, JIntArray, JObject, JObjectArray, JValue};
use jni::refs::Global;
use jni::{jni_sig, jni_str};

/// Seconds per JNI round trip of a trivial static Java call (`Math.abs`), the floor under
/// every call [`MicroRtsVecEnv`] makes (`benches/microrts.rs` reports it).
pub fn jni_call_seconds(iters: usize) -> Result<f64, EnvError> {
    let vm = jvm::jvm(&default_root())?;
    vm.attach_current_thread(|env| -> jni::errors::Result<f64> {
        let t0 = std::time::Instant::now();
        for i in 0..iters {
            env.call_static_method(
                jni_str!("java/lang/Math"),
                jni_str!("abs"),
                jni_sig!("(I)I"),
                &[JValue::Int(-(i as i32))],
            )?;
        }
        Ok(t0.elapsed().as_secs_f64() / iters.max(1) as f64)
    })
    .map_err(|e| java_err("microRTS", "JNI round trip", e))
}

/// N microRTS games against bots (and self-play games, two envs each), stepped together by
/// the engine.
pub struct MicroRtsVecEnv {
    config: MicroRtsConfig,
    id: String,
    map_path: String,
    height: usize,
    width: usize,
    jvm: &'static jni::JavaVM,
    client: Global<JObject<'static>>,
    players: Global<JIntArray<'static>>,
    // Shared with the JVM through direct buffers: allocated once, never resized or moved.
    obs_raw: Box<[i32]>,
    mask_raw: Box<[i32]>,
    act_raw: Box<[i32]>,
    obs: Vec<f32>,
    source: Vec<bool>,
    pub(super) reward: Vec<f64>,
    pub(super) raw_reward: Vec<[f64; 6]>,
    pub(super) terminated: Vec<bool>,
    pub(super) truncated: Vec<bool>,
    episode_steps: Vec<usize>,
    /// Envs that play as player 1 (the second seat of each self-play game).
    player1: Vec<bool>,
    needs_reset: bool,
    closed: bool,
}

/// What one step of [`MicroRtsVecEnv`] returns; slices have one entry per env (`obs`, `mask`
/// per cell).
pub struct MicroRtsStep<'a> {
    /// `n × H × W × 27` one-hot observation.
    pub obs: &'a [f32],
    /// `n × H·W × 78`: the valid values of each action component per cell (1 valid, 0 not).
    pub mask: &'a [i32],
    /// `n × H·W`: cells holding an own unit that can be given an action.
    pub source: &'a [bool],
    pub reward: &'a [f64],
    pub raw_reward: &'a [[f64; 6]],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
}

fn java_err(env_id: &str, what: &str, e: jni::errors::Error) -> EnvError {
    let reason = match &e {
        jni::errors::Error::CaughtJavaException { name, msg, .. } => {
            format!("{what}: Java exception {name}: {msg}")
        }
        other => format!("{what}: {other}"),
    };
    EnvError::Backend {
        env: env_id.to_string(),
        reason,
    }
}

fn int_buffer<'a>(env: &mut jni::Env<'a>, mem: &mut [i32]) -> jni::errors::Result<JObject<'a>> {
    // SAFETY: `mem` is a heap buffer owned by the MicroRtsVecEnv that outlives the Java client
    // (the client is closed in Drop before the buffers are freed) and is never reallocated.
    let bb = unsafe { env.new_direct_byte_buffer(mem.as_mut_ptr() as *mut u8, mem.len() * 4)? };
    let order = env
        .call_static_method(
            jni_str!("java/nio/ByteOrder"),
            jni_str!("nativeOrder"),
            jni_sig!("()Ljava/nio/ByteOrder;"),
            &[],
        )?
        .l()?;
    let bb = env
        .call_method(
            &bb,
            jni_str!("order"),
            jni_sig!("(Ljava/nio/ByteOrder;)Ljava/nio/ByteBuffer;"),
            &[JValue::Object(&order)],
        )?
        .l()?;
    env.call_method(
        &bb,
        jni_str!("asIntBuffer"),
        jni_sig!("()Ljava/nio/IntBuffer;"),
        &[],
    )?
    .l()
}

/// Has the engine write the current masks into the shared mask buffer (before every step,
/// as the engine requires).
fn fetch_masks(
    env: &mut jni::Env<'_>,
    client: &Global<JObject<'static>>,
) -> jni::errors::Result<()> {
    env.call_method(
        client.as_obj(),
        jni_str!("getMasks"),
        jni_sig!("(I)V"),
        &[JValue::Int(0)],
    )?;
    Ok(())
}

impl MicroRtsVecEnv {
    /// Starts the JVM (first use), finds the map and builds the games; [`Self::reset`] next.
    pub fn new(config: MicroRtsConfig) -> Result<Self, EnvError> {
        let id = config.id();
        // Self-play games first (two envs each: player 0, then player 1), as the engine
        // orders them; then one env per bot.
        let games = config
            .opponents
            .iter()
            .filter(|b| **b == Bot::SelfPlay)
            .count();
        let bots: Vec<Bot> = config
            .opponents
            .iter()
            .copied()
            .filter(|b| *b != Bot::SelfPlay)
            .collect();
        let n = 2 * games + bots.len();
        if n == 0 {
            return Err(EnvError::Backend {
                env: id,
                reason: "needs at least one opponent (one env per opponent)".into(),
            });
        }
        if config.max_steps == 0 {
            return Err(EnvError::Backend {
                env: id,
                reason: "max_steps must be at least 1".into(),
            });
        }
        if let Some((i, w)) = config
            .reward_weights
            .iter()
            .enumerate()
            .find(|(_, w)| !w.is_finite())
        {
            return Err(EnvError::Backend {
                env: id,
                reason: format!(
                    "reward weight {i} ({}) is {w}: the weights must be finite",
                    REWARD_NAMES[i]
                ),
            });
        }
        let root = config.root.clone().unwrap_or_else(default_root);
        let jvm = jvm::jvm(&root)?;
        let map_path = find_map(&root, &config.map)?;
        let (width, height) = map_size(&root.join(&map_path))?;
        let cells = width * height;
        let mut obs_raw = vec![0i32; n * cells * OBS_CHANNELS].into_boxed_slice();
        let mut mask_raw = vec![0i32; n * cells * MASK_DIM].into_boxed_slice();
        let mut act_raw = vec![0i32; n * cells * ACTION_COMPONENTS.len()].into_boxed_slice();
        let root_str = root.to_string_lossy().into_owned();
        let (client, players) = jvm
            .attach_current_thread(|env| -> jni::errors::Result<_> {
                let utt =
                    env.new_object(jni_str!("rts/units/UnitTypeTable"), jni_sig!("()V"), &[])?;
                let rfs = env.new_object_array(
                    6,
                    jni_str!("ai/rewardfunction/RewardFunctionInterface"),
                    JObject::null(),
                )?;
                let classes = [
                    jni_str!("ai/rewardfunction/WinLossRewardFunction"),
                    jni_str!("ai/rewardfunction/ResourceGatherRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceWorkerRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceBuildingRewardFunction"),
                    jni_str!("ai/rewardfunction/AttackRewardFunction"),
                    jni_str!("ai/rewardfunction/ProduceCombatUnitRewardFunction"),
                ];
                for (i, c) in classes.into_iter().enumerate() {
                    let rf = env.new_object(c, jni_sig!("()V"), &[])?;
                    rfs.set_element(env, i, &rf)?;
                }
                let ais = env.new_object_array(
                    bots.len() as i32,
                    jni_str!("ai/core/AI"),
                    JObject::null(),
                )?;
                for (i, bot) in bots.iter().enumerate() {
                    let class = jni::strings::JNIString::from(bot.class());
                    let ai = if bot.no_arg() {
                        env.new_object(&class, jni_sig!("()V"), &[])?
                    } else {
                        env.new_object(
                            &class,
                            jni_sig!("(Lrts/units/UnitTypeTable;)V"),
                            &[JValue::Object(&utt)],
                        )?
                    };
                    ais.set_element(env, i, &ai)?;
                }
                let jroot = env.new_string(&root_str)?;
                let jmap = env.new_string(&map_path)?;
                let ob = int_buffer(env, &mut obs_raw)?;
                let mb = int_buffer(env, &mut mask_raw)?;
                let ab = int_buffer(env, &mut act_raw)?;
                let client = env.new_object(
                    jni_str!("tests/JNIGridnetSharedMemVecClient"),
                    jni_sig!("(III[Lai/rewardfunction/RewardFunctionInterface;Ljava/lang/String;Ljava/lang/String;[Lai/core/AI;Lrts/units/UnitTypeTable;ZLjava/nio/IntBuffer;Ljava/nio/IntBuffer;Ljava/nio/IntBuffer;I)V"),
                    &[
                        JValue::Int(2 * games as i32),
                        JValue::Int(bots.len() as i32),
                        JValue::Int(config.max_steps as i32),
                        JValue::Object(&rfs),
                        JValue::Object(&jroot),
                        JValue::Object(&jmap),
                        JValue::Object(&ais),
                        JValue::Object(&utt),
                        JValue::Bool(false),
                        JValue::Object(&ob),
                        JValue::Object(&mb),
                        JValue::Object(&ab),
                        JValue::Int(config.threads as i32),
                    ],
                )?;
                let players = env.new_int_array(n)?;
                Ok((env.new_global_ref(client)?, env.new_global_ref(players)?))
            })
            .map_err(|e| java_err(&id, "starting the games", e))?;
        Ok(MicroRtsVecEnv {
            id,
            map_path,
            height,
            width,
            jvm,
            client,
            players,
            obs_raw,
            mask_raw,
            act_raw,
            obs: vec![0.0; n * cells * OBS_CHANNELS],
            source: vec![false; n * cells],
            reward: vec![0.0; n],
            raw_reward: vec![[0.0; 6]; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            episode_steps: vec![0; n],
            player1: (0..n).map(|e| e < 2 * games && e % 2 == 1).collect(),
            needs_reset: true,
            closed: false,
            config,
        })
    }

    /// Envs: two per self-play game (first), one per bot.
    pub fn num_envs(&self) -> usize {
        self.reward.len()
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn width(&self) -> usize {
        self.width
    }
    pub fn id(&self) -> &str {
        &self.id
    }
    pub fn config(&self) -> &MicroRtsConfig {
        &self.config
    }
    /// The map's path inside the engine folder.
    pub fn map_path(&self) -> &str {
        &self.map_path
    }
    /// `n × H × W × 27` one-hot observation of the current step.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// `n × H·W × 78` mask of the current step (1 valid, 0 not; the engine's own buffer).
    pub fn mask(&self) -> &[i32] {
        &self.mask_raw
    }
    /// `n × H·W`: cells whose unit can be given an action now.
    pub fn source(&self) -> &[bool] {
        &self.source
    }

    /// Starts every game afresh. (The engine's games are deterministic given the bots; the
    /// seeded randomness of a run is the policy's.)
    pub fn reset(&mut self) -> Result<&[f32], EnvError> {
        let (client, players) = (&self.client, &self.players);
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.call_method(
                    client.as_obj(),
                    jni_str!("reset"),
                    jni_sig!("([I)Lai/jni/Responses;"),
                    &[JValue::Object(players.as_obj())],
                )?;
                fetch_masks(env, client)?;
                Ok(())
            })
            .map_err(|e| java_err(&self.id, "reset", e))?;
        self.episode_steps.iter_mut().for_each(|s| *s = 0);
        self.needs_reset = false;
        self.decode();
        Ok(&self.obs)
    }

    /// Applies `actions` (`n × H·W × 7` component values; only cells with an own unit that can
    /// act are read) and returns the next step.
    pub fn step(&mut self, actions: &[i32]) -> Result<MicroRtsStep<'_>, EnvError> {
        self.step_engine(actions)?;
        self.decode();
        Ok(MicroRtsStep {
            obs: &self.obs,
            mask: &self.mask_raw,
            source: &self.source,
            reward: &self.reward,
            raw_reward: &self.raw_reward,
            terminated: &self.terminated,
            truncated: &self.truncated,
        })
    }

    /// [`Self::step`] without decoding the observation and mask into pgae's encoding (the
    /// engine's own buffers are updated): what `benches/microrts.rs` times as the engine's
    /// share. Rewards and done flags are read.
    pub fn step_engine(&mut self, actions: &[i32]) -> Result<(), EnvError> {
        if self.closed {
            return Err(EnvError::Backend {
                env: self.id.clone(),
                reason: "the games were closed".into(),
            });
        }
        if self.needs_reset {
            return Err(EnvError::NotReset {
                env: self.id.clone(),
            });
        }
        let k = ACTION_COMPONENTS.len();
        if actions.len() != self.act_raw.len() {
            return Err(EnvError::BadAction {
                env: self.id.clone(),
                expected: format!(
                    "{} envs × {} cells × {k} components = {} values",
                    self.num_envs(),
                    self.height * self.width,
                    self.act_raw.len()
                ),
                got: format!("{} values", actions.len()),
            });
        }
        if let Some((i, &a)) = actions
            .iter()
            .enumerate()
            .find(|&(i, &a)| a < 0 || a as usize >= ACTION_COMPONENTS[i % k])
        {
            let cell = (i / k) % (self.height * self.width);
            return Err(EnvError::BadAction {
                env: self.id.clone(),
                expected: format!(
                    "component {} of a cell's action in 0..{}",
                    i % k,
                    ACTION_COMPONENTS[i % k]
                ),
                got: format!(
                    "{a} at env {}, cell {cell}",
                    i / k / (self.height * self.width)
                ),
            });
        }
        self.act_raw.copy_from_slice(actions);
        let n = self.num_envs();
        let (client, players) = (&self.client, &self.players);
        let raw = &mut self.raw_reward;
        let mut done = vec![false; n];
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.with_local_frame(16 + 2 * n, |env| -> jni::errors::Result<()> {
                    let r = env
                        .call_method(
                            client.as_obj(),
                            jni_str!("gameStep"),
                            jni_sig!("([I)Lai/jni/Responses;"),
                            &[JValue::Object(players.as_obj())],
                        )?
                        .l()?;
                    let rew = env
                        .get_field(&r, jni_str!("reward"), jni_sig!("[[D"))?
                        .l()?;
                    let rew = unsafe { JObjectArray::<JObject>::from_raw(env, rew.into_raw()) };
                    let dn = env.get_field(&r, jni_str!("done"), jni_sig!("[[Z"))?.l()?;
                    let dn = unsafe { JObjectArray::<JObject>::from_raw(env, dn.into_raw()) };
                    let mut flag = [false; 1];
                    for e in 0..n {
                        let re = rew.get_element(env, e)?;
                        let re = unsafe { JDoubleArray::from_raw(env, re.into_raw()) };
                        re.get_region(env, 0, &mut raw[e])?;
                        let de = dn.get_element(env, e)?;
                        let de = unsafe { JBooleanArray::from_raw(env, de.into_raw()) };
                        de.get_region(env, 0, &mut flag)?;
                        done[e] = flag[0];
                    }
                    fetch_masks(env, client)?;
                    Ok(())
                })
            })
            .map_err(|e| java_err(&self.id, "step", e))?;
        for e in 0..n {
            self.episode_steps[e] += 1;
            let r = &self.raw_reward[e];
            self.reward[e] = r
                .iter()
                .zip(&self.config.reward_weights)
                .map(|(a, b)| a * b)
                .sum();
            let cut = done[e] && r[0] == 0.0 && self.episode_steps[e] >= self.config.max_steps;
            self.truncated[e] = cut;
            self.terminated[e] = done[e] && !cut;
            if done[e] {
                self.episode_steps[e] = 0;
            }
        }
        Ok(())
    }

    /// The engine's buffers into gym-microrts' encoding: its shared-memory client leaves a
    /// plane group all zero where the Python env one-hot encodes the value 0, and gives no
    /// source bit (a cell is a source where any of its 78 entries is valid). The mask is the
    /// engine's buffer itself (0/1), read in place.
    fn decode(&mut self) {
        const OFFSETS: [usize; 5] = [0, 5, 10, 13, 21];
        let cells = self.height * self.width;
        for (i, (src, dst)) in self
            .obs_raw
            .chunks_exact(OBS_CHANNELS)
            .zip(self.obs.chunks_exact_mut(OBS_CHANNELS))
            .enumerate()
        {
            let src: &[i32; OBS_CHANNELS] = src.try_into().expect("27 channels");
            let dst: &mut [f32; OBS_CHANNELS] = dst.try_into().expect("27 channels");
            for (o, p) in OFFSETS.into_iter().zip(PLANES) {
                let mut any = 0;
                for i in o..o + p {
                    let v = (src[i] != 0) as i32;
                    any |= v;
                    dst[i] = v as f32;
                }
                if any == 0 {
                    dst[o] = 1.0;
                }
            }
            // gym-microrts' quirk, kept for parity: seen as player 1, a resource (unit type
            // 0, plane value 1) shows owner 1 ("self") where the shared-memory client gives 0.
            if self.player1[i / cells] && dst[14] == 1.0 {
                dst[10..13].copy_from_slice(&[0.0, 1.0, 0.0]);
            }
        }
        for (m, s) in self
            .mask_raw
            .chunks_exact(MASK_DIM)
            .zip(self.source.iter_mut())
        {
            let m: &[i32; MASK_DIM] = m.try_into().expect("78 mask entries");
            *s = m.iter().fold(0, |a, &x| a | x) != 0;
        }
    }

    /// Decodes the engine's buffers after [`Self::step_engine`] (what [`Self::step`] does).
    pub fn refresh(&mut self) {
        self.decode();
    }

    /// Ends the games (also done on drop).
    pub fn close(&mut self) -> Result<(), EnvError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        let client = &self.client;
        self.jvm
            .attach_current_thread(|env| -> jni::errors::Result<()> {
                env.call_method(client.as_obj(), jni_str!("close"), jni_sig!("()V"), &[])?;
                Ok(())
            })
            .map_err(|e| java_err(&self.id, "close", e))
    }
}

impl Drop for MicroRtsVecEnv {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            tracing::warn!("{e}");
        }
    }
}
