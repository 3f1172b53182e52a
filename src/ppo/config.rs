//! PPO hyperparameters. One list of fields, with doc comments that are also the CLI help
//! (`pgae train --help`), produces [`PpoConfig`] (TOML-loadable) and [`PpoOverrides`] (every
//! field as an optional `--flag`), so the two can never drift apart.

use crate::gae::{self, Bootstrap, GaeParams, PartialRule};
use serde::{Deserialize, Serialize};

macro_rules! ppo_config {
    ($( $(#[doc = $doc:expr])* $name:ident : $ty:ty = $default:expr ),* $(,)?) => {
        /// PPO with partial GAE: every hyperparameter of a run.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct PpoConfig {
            $( $(#[doc = $doc])* pub $name: $ty, )*
        }

        impl Default for PpoConfig {
            fn default() -> Self {
                Self { $( $name: $default, )* }
            }
        }

        /// [`PpoConfig`] with every field optional: what a command line, a config file, a sweep
        /// cell or a UI changes (applied by [`PpoConfig::with`]).
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[cfg_attr(not(target_arch = "wasm32"), derive(clap::Args))]
        pub struct PpoOverrides {
            $(
                $(#[doc = $doc])*
                #[cfg_attr(not(target_arch = "wasm32"), arg(long, help_heading = "Hyperparameters"))]
                pub $name: Option<$ty>,
            )*
        }

        impl PpoOverrides {
            /// Writes every field that is set into `config` (no ε-follows-T rule: that is
            /// [`PpoConfig::with`]).
            fn apply(&self, config: &mut PpoConfig) {
                $( if let Some(v) = &self.$name { config.$name = v.clone(); } )*
            }

            /// The names of the fields that are set, in [`PpoConfig`]'s order.
            pub fn names(&self) -> Vec<&'static str> {
                let mut out = vec![];
                $( if self.$name.is_some() { out.push(stringify!($name)); } )*
                out
            }
        }
    };
}

ppo_config! {
    /// Number of parallel environments N.
    num_envs: usize = 8,
    /// Rollout length T: steps per environment in each window.
    horizon: usize = 128,
    /// Partial parameter ε (1 ≤ ε ≤ T): train on the first ε advantages of a window, carry the
    /// other T−ε samples into the next window (all steps up to an episode end are used). ε = T is
    /// plain PPO: `T` says so whatever T is. `auto`: chosen after every update from the
    /// measured bias (see --auto-tau; `--partial auto:0.2` sets τ as well).
    partial: PartialRule = PartialRule::Fixed(128),
    /// `--partial auto`: the next ε is the longest prefix of the window whose estimated |B_t|
    /// stays ≤ τ · std of the used advantages.
    auto_tau: f32 = 0.1,
    /// `--partial auto`: the smallest ε it chooses (0: T/8).
    auto_min_partial: usize = 0,
    /// Discount factor γ.
    gamma: f32 = 0.99,
    /// GAE λ.
    gae_lambda: f32 = 0.95,
    /// What a window's last step bootstraps from when its episode goes on: `value` (CleanRL,
    /// SB3) or `zero` (paper Eq. 12).
    bootstrap: Bootstrap = Bootstrap::Value,
    /// Adam learning rate.
    learning_rate: f32 = 3e-4,
    /// Anneal the learning rate linearly to 0 over the run.
    anneal_lr: bool = true,
    /// Epochs K over each batch.
    update_epochs: usize = 10,
    /// Minibatches per epoch (the batch split into this many; see `minibatch_size`).
    num_minibatches: usize = 32,
    /// Samples per minibatch instead: 0 splits the batch into `num_minibatches` (CleanRL);
    /// n > 0 takes minibatches of n samples whatever the batch's size, the last one smaller
    /// (the authors' script: 128), so T and ε do not change the minibatch.
    minibatch_size: usize = 0,
    /// Surrogate clipping coefficient.
    clip_coef: f32 = 0.2,
    /// Clip the value loss around the old values (CleanRL's `clip_vloss`).
    clip_vloss: bool = true,
    /// Value loss coefficient.
    vf_coef: f32 = 0.5,
    /// Entropy bonus coefficient.
    ent_coef: f32 = 0.0,
    /// Global gradient-norm clipping threshold (0 disables it).
    max_grad_norm: f32 = 0.5,
    /// Normalize advantages per minibatch (skipped for minibatches of one sample).
    norm_adv: bool = true,
    /// Hidden units per layer of the actor and the critic.
    hidden: usize = 64,
    /// Hidden layers of the actor and the critic.
    layers: usize = 2,
    /// Append two NoisyLinear layers (factorized Gaussian noise, resampled every rollout) to
    /// the actor, as the paper does for exploration.
    noisy: bool = false,
    /// Normalize observations with running statistics (saved in checkpoints).
    norm_obs: bool = false,
    /// Scale rewards by the running std of the discounted return (saved in checkpoints).
    norm_reward: bool = false,
    /// Recompute the behaviour log-probs of carried samples with the current policy instead of
    /// keeping the ones recorded when they were collected (the authors keep them).
    recompute_logprob: bool = false,
    /// Total environment steps of the run.
    total_steps: usize = 1_000_000,
    /// Also stop once the run has used this many seconds of CPU time (all its threads, summed
    /// over resumes; 0: no limit): an equal-compute budget, as the paper's "after one hour of
    /// training", that a paused or core-sharing run gets in full. The run is the unbudgeted one
    /// step for step, cut at the first iteration that reaches it.
    cpu_budget_s: f64 = 0.0,
    /// Seed of the run (networks, sampling, environments).
    seed: u64 = 1,
}

/// Named hyperparameter sets, kept as data: `configs/presets/<name>.toml` (fields over
/// [`PpoConfig::default`], or over another preset named by `base`), compiled in by build.rs;
/// `pgae presets` prints them. Each file's comment says where its values come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(not(target_arch = "wasm32"), derive(clap::ValueEnum))]
pub enum Preset {
    /// The paper's MuJoCo setting (configs/presets/paper.toml).
    Paper,
    /// CleanRL's `ppo_continuous_action.py` defaults (configs/presets/cleanrl.toml).
    Cleanrl,
    /// The paper authors' MuJoCo script, as far as pgae's knobs reach
    /// (configs/presets/authors.toml).
    Authors,
    /// gym-microrts' reference gridnet agent `ppo_gridnet.py` (configs/presets/microrts.toml).
    Microrts,
}

impl Preset {
    pub const ALL: [Preset; 4] = [
        Preset::Paper,
        Preset::Cleanrl,
        Preset::Authors,
        Preset::Microrts,
    ];

    /// The preset's file as written (comments included): its documentation.
    pub fn toml(self) -> &'static str {
        match self {
            Preset::Paper => include_str!("../../configs/presets/paper.toml"),
            Preset::Cleanrl => include_str!("../../configs/presets/cleanrl.toml"),
            Preset::Authors => include_str!("../../configs/presets/authors.toml"),
            Preset::Microrts => include_str!("../../configs/presets/microrts.toml"),
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Preset::Paper => "paper",
            Preset::Cleanrl => "cleanrl",
            Preset::Authors => "authors",
            Preset::Microrts => "microrts",
        })
    }
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Preset::ALL
            .into_iter()
            .find(|p| p.to_string() == s)
            .ok_or_else(|| {
                format!("unknown preset `{s}`: use `paper`, `authors`, `cleanrl` or `microrts`")
            })
    }
}

/// Tuned hyperparameters per environment, as RL Baselines3 Zoo keeps them: `configs/<id>.toml`
/// (any subset of the fields, over [`PpoConfig::default`]), compiled in (build.rs turns the
/// files into one JSON object: `{"<id>": {field: value, …}, …}`). Environments without a file
/// use the `cleanrl` preset, microRTS ids (`MicroRTS-…`) the `microrts` one.
pub const ENV_CONFIGS_JSON: &str = include_str!(concat!(env!("OUT_DIR"), "/env_configs.json"));

/// `configs/presets/*.toml` as build.rs compiled them: `{"<preset>": {field: value, …}, …}`
/// (a `base` already resolved).
pub const PRESETS_JSON: &str = include_str!(concat!(env!("OUT_DIR"), "/presets.json"));

/// The fields of one entry of a compiled JSON object of configs.
fn compiled(all: &str, key: &str) -> Option<PpoOverrides> {
    let all: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(all).expect("build.rs writes a JSON object");
    let fields = all.get(key)?;
    Some(serde_json::from_value(fields.clone()).unwrap_or_else(|e| panic!("configs: `{key}`: {e}")))
}

impl PpoOverrides {
    /// A TOML table of fields (any subset). An unknown field is refused by name.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// A TOML table already parsed (a sweep file's cell or variant).
    pub fn from_table(table: &toml::Table) -> Result<Self, String> {
        toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())
    }
}

/// The largest `num_envs` pgae accepts (EnvPool's and Isaac Gym's largest settings are a few
/// thousand).
pub const MAX_NUM_ENVS: usize = 16_384;
/// The largest T.
pub const MAX_HORIZON: usize = 1 << 20;
/// The largest hidden width of the MLP.
pub const MAX_HIDDEN: usize = 16_384;
/// The most hidden layers.
pub const MAX_LAYERS: usize = 64;
/// The most epochs per update.
pub const MAX_UPDATE_EPOCHS: usize = 10_000;

impl PpoConfig {
    pub fn preset(p: Preset) -> Self {
        let fields =
            compiled(PRESETS_JSON, &p.to_string()).expect("build.rs compiles every preset");
        PpoConfig::default().with(&fields)
    }

    /// Hyperparameters tuned for one environment (its `configs/<id>.toml`), used when no
    /// preset is given.
    pub fn for_env(id: &str) -> Self {
        match compiled(ENV_CONFIGS_JSON, id) {
            Some(fields) => PpoConfig::default().with(&fields),
            None if id.starts_with("MicroRTS-") => PpoConfig::preset(Preset::Microrts),
            None => PpoConfig::preset(Preset::Cleanrl),
        }
    }

    /// `self` with the fields that `o` sets: the one way a hyperparameter changes, for
    /// presets, config files, flags, sweep cells and variants, and the app's commands to a
    /// running trainer. ε follows T: a change of T that gives no ε keeps plain PPO (ε = T) when
    /// `self` had it, and `partial = "T"` stands for the resulting T.
    pub fn with(&self, o: &PpoOverrides) -> Self {
        let mut next = self.clone();
        o.apply(&mut next);
        if o.horizon.is_some() && o.partial.is_none() && self.partial == self.horizon {
            next.partial = PartialRule::Full;
        }
        next.partial = next.partial.at(next.horizon);
        next
    }

    /// The configuration of a run, resolved in one place for `train`, `bench`, `sweep` and the
    /// app: the environment's tuned defaults (or `preset`), then a TOML text (any subset of the
    /// fields), then `overrides` (flags), each layer through [`PpoConfig::with`]. The result
    /// is validated.
    pub fn resolve(
        env_id: &str,
        preset: Option<Preset>,
        toml: Option<&str>,
        overrides: &PpoOverrides,
    ) -> Result<Self, String> {
        let cfg = Self::assemble(env_id, preset, toml, overrides)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// [`PpoConfig::resolve`] without the validation (an error is a bad TOML text only): the
    /// app assembles its run this way and lets the trainer report an invalid setting.
    pub fn assemble(
        env_id: &str,
        preset: Option<Preset>,
        toml: Option<&str>,
        overrides: &PpoOverrides,
    ) -> Result<Self, String> {
        let mut cfg = PpoConfig::base(env_id, preset);
        if let Some(text) = toml {
            cfg = cfg.merge_toml(text)?;
        }
        Ok(cfg.with(overrides))
    }

    /// What a run starts from before any field is set: the preset, or the environment's
    /// tuned defaults.
    pub fn base(env_id: &str, preset: Option<Preset>) -> Self {
        match preset {
            Some(p) => PpoConfig::preset(p),
            None => PpoConfig::for_env(env_id),
        }
    }

    pub fn gae_params(&self) -> GaeParams {
        GaeParams {
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            bootstrap: self.bootstrap,
        }
    }

    /// Every bound a run relies on; the message names the field to change.
    pub fn validate(&self) -> Result<(), String> {
        gae::validate_partial(self.horizon, self.partial.initial(self.horizon))
            .map_err(|e| e.to_string())?;
        if self.auto_min_partial > self.horizon {
            return Err(format!(
                "auto_min_partial = {} is larger than T = {}; lower --auto-min-partial",
                self.auto_min_partial, self.horizon
            ));
        }
        if !(self.auto_tau.is_finite() && self.auto_tau >= 0.0) {
            return Err(format!(
                "auto_tau must be a finite number ≥ 0, got {}",
                self.auto_tau
            ));
        }
        self.gae_params().validate().map_err(|e| e.to_string())?;
        // Bounds far above any real setting, so that a typo (`num_envs = 100000000`) is
        // refused before the environments or the buffer are allocated; the memory a setting
        // needs is checked against the machine once the spaces are known
        // ([`PpoConfig::memory_estimate`]).
        let bounded = [
            ("num_envs", self.num_envs, MAX_NUM_ENVS),
            ("horizon", self.horizon, MAX_HORIZON),
            ("hidden", self.hidden, MAX_HIDDEN),
            ("layers", self.layers, MAX_LAYERS),
            ("update_epochs", self.update_epochs, MAX_UPDATE_EPOCHS),
        ];
        for (name, v, max) in bounded {
            if v > max {
                return Err(format!(
                    "{name} = {v} is above pgae's limit of {max} (a typo? real settings are far below it); lower {name}"
                ));
            }
        }
        let positive = [
            ("num_envs", self.num_envs),
            ("update_epochs", self.update_epochs),
            ("num_minibatches", self.num_minibatches),
            ("hidden", self.hidden),
            ("total_steps", self.total_steps),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(format!("{name} must be at least 1"));
            }
        }
        let smallest = self.num_envs * self.smallest_partial();
        if self.minibatch_size == 0 && self.num_minibatches > smallest {
            return Err(format!(
                "num_minibatches = {} is larger than the smallest batch (num_envs × ε = {smallest}); lower --num-minibatches",
                self.num_minibatches,
            ));
        }
        if !(self.cpu_budget_s.is_finite() && self.cpu_budget_s >= 0.0) {
            return Err(format!(
                "cpu_budget_s must be a finite number of seconds ≥ 0 (0: no limit), got {}",
                self.cpu_budget_s
            ));
        }
        let finite_nonneg = [
            ("learning_rate", self.learning_rate),
            ("clip_coef", self.clip_coef),
            ("vf_coef", self.vf_coef),
            ("ent_coef", self.ent_coef),
            ("max_grad_norm", self.max_grad_norm),
        ];
        for (name, v) in finite_nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be a finite number ≥ 0, got {v}"));
            }
        }
        Ok(())
    }

    /// Samples per minibatch of a batch of `total` (`minibatch_size`, or the batch split into
    /// `num_minibatches`).
    pub fn minibatch_size_for(&self, total: usize) -> usize {
        if self.minibatch_size > 0 {
            self.minibatch_size
        } else {
            total.div_ceil(self.num_minibatches).max(1)
        }
    }

    /// Bytes this configuration allocates for (the rollout buffer, the networks with their
    /// gradients, Adam's two moments and the acting copy), for observations of `obs_dim`
    /// floats, actions of `act_dim` and action masks of `mask_dim` bytes per step; `mlp`:
    /// whether the networks are the MLP (`hidden`, `layers`) rather than the fixed gridnet.
    /// An estimate from the buffer's and the layers' shapes, checked before anything is built.
    pub fn memory_estimate(
        &self,
        obs_dim: usize,
        act_dim: usize,
        mask_dim: usize,
        mlp: bool,
    ) -> (f64, f64) {
        let cells = (self.num_envs as f64) * (self.horizon as f64);
        // obs and final_obs, actions, 4 f32 scalars (logprob, reward, raw reward as f64 = 2),
        // the flags and the step index (8 bytes), the mask.
        let per_cell = 4.0 * (2 * obs_dim + act_dim) as f64 + 4.0 * 4.0 + 10.0 + mask_dim as f64;
        // The update's batch copies the trained samples once more.
        let buffer = cells * per_cell * 2.0;
        let nets = if mlp {
            let (h, l) = (self.hidden as f64, self.layers.max(1) as f64);
            let one = obs_dim as f64 * h + (l - 1.0) * h * h + h * (act_dim as f64 + 1.0);
            // actor + critic; weights, gradients, Adam m and v, the acting copy.
            2.0 * one * 4.0 * 5.0
        } else {
            0.0
        };
        (buffer, nets)
    }

    /// The smallest ε a window can train on: the fixed ε, or `auto`'s lower clamp.
    pub fn smallest_partial(&self) -> usize {
        match self.partial {
            PartialRule::Fixed(e) => e,
            PartialRule::Full => self.horizon,
            PartialRule::Auto => gae::partial_min(self.horizon, self.auto_min_partial),
        }
    }

    /// Reads a TOML file of fields (any subset; the rest keep `self`'s values), through
    /// [`PpoConfig::with`].
    pub fn merge_toml(&self, text: &str) -> Result<Self, String> {
        Ok(self.with(&PpoOverrides::from_toml(text)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The presets as they were written in Rust before they became data (the reference
    /// the TOML files must reproduce field for field).
    fn preset_as_code(p: Preset) -> PpoConfig {
        match p {
            Preset::Paper => PpoConfig {
                num_envs: 32,
                horizon: 512,
                partial: PartialRule::Fixed(256),
                bootstrap: Bootstrap::Zero,
                learning_rate: 2.5e-4,
                anneal_lr: false,
                update_epochs: 2,
                clip_vloss: false,
                vf_coef: 1.0,
                norm_adv: false,
                noisy: true,
                ..PpoConfig::default()
            },
            Preset::Cleanrl => PpoConfig {
                num_envs: 1,
                horizon: 2048,
                partial: PartialRule::Fixed(2048),
                norm_obs: true,
                norm_reward: true,
                ..PpoConfig::default()
            },
            Preset::Authors => PpoConfig {
                num_envs: 8,
                horizon: 512,
                partial: PartialRule::Fixed(384),
                update_epochs: 10,
                num_minibatches: 24,
                norm_adv: true,
                vf_coef: 4.0,
                ent_coef: 0.01,
                max_grad_norm: 0.0,
                noisy: true,
                ..preset_as_code(Preset::Paper)
            },
            Preset::Microrts => PpoConfig {
                num_envs: 24,
                horizon: 256,
                partial: PartialRule::Fixed(256),
                learning_rate: 2.5e-4,
                anneal_lr: true,
                update_epochs: 4,
                num_minibatches: 4,
                clip_coef: 0.1,
                clip_vloss: true,
                vf_coef: 0.5,
                ent_coef: 0.01,
                max_grad_norm: 0.5,
                norm_adv: true,
                norm_obs: false,
                norm_reward: false,
                noisy: false,
                total_steps: 100_000_000,
                ..PpoConfig::default()
            },
        }
    }

    #[test]
    fn presets_as_data_equal_the_presets_as_code() {
        for p in Preset::ALL {
            assert_eq!(PpoConfig::preset(p), preset_as_code(p), "{p}");
            assert!(
                p.toml().starts_with('#'),
                "{p}: the file says where it comes from"
            );
        }
    }

    #[test]
    fn partial_t_is_t_and_follows_it() {
        let c = PpoConfig::default()
            .merge_toml("horizon = 64\npartial = \"T\"")
            .unwrap();
        assert_eq!(c.partial, PartialRule::Fixed(64));
        // A later layer that changes T alone keeps ε = T; one that gives ε keeps it.
        let o = PpoOverrides {
            horizon: Some(16),
            ..Default::default()
        };
        assert_eq!(c.with(&o).partial, PartialRule::Fixed(16));
        let c = PpoConfig::default()
            .merge_toml("horizon = 64\npartial = 8")
            .unwrap();
        assert_eq!(c.with(&o).partial, PartialRule::Fixed(8));
        let flag: PartialRule = "T".parse().unwrap();
        assert_eq!(flag, PartialRule::Full);
    }

    #[test]
    fn paper_preset_is_the_papers_setting() {
        let p = PpoConfig::preset(Preset::Paper);
        assert_eq!(
            (p.horizon, p.partial, p.num_envs, p.update_epochs, p.hidden),
            (512, PartialRule::Fixed(256), 32, 2, 64)
        );
        assert_eq!(
            (
                p.gamma,
                p.gae_lambda,
                p.clip_coef,
                p.vf_coef,
                p.learning_rate
            ),
            (0.99, 0.95, 0.2, 1.0, 2.5e-4)
        );
        assert!(!p.clip_vloss && !p.norm_adv);
        p.validate().unwrap();
        PpoConfig::preset(Preset::Cleanrl).validate().unwrap();
        let a = PpoConfig::preset(Preset::Authors);
        assert_eq!(
            (a.num_envs, a.horizon, a.partial, a.update_epochs),
            (8, 512, PartialRule::Fixed(384), 10)
        );
        // Minibatches of ≈128 of the 8 × 384 used samples, as the authors' script.
        assert_eq!(a.num_envs * 384 / a.num_minibatches, 128);
        assert_eq!((a.vf_coef, a.ent_coef, a.max_grad_norm), (4.0, 0.01, 0.0));
        assert!(a.norm_adv && a.noisy && !a.norm_obs && !a.clip_vloss);
        a.validate().unwrap();
        for e in crate::env::registry() {
            PpoConfig::for_env(e.id).validate().unwrap();
        }
    }

    #[test]
    fn minibatches_by_count_or_by_size() {
        let mut c = PpoConfig::preset(Preset::Authors);
        // 8 envs × 384 used = 3 072 samples in 24 minibatches of 128; 8 × 64 = 512 in 24 of 22.
        assert_eq!(c.minibatch_size_for(3072), 128);
        assert_eq!(c.minibatch_size_for(512), 22);
        c.minibatch_size = 128;
        assert_eq!(c.minibatch_size_for(512), 128);
        assert_eq!(c.minibatch_size_for(100_000), 128);
        // By size, ε may make batches smaller than num_minibatches.
        c.partial = PartialRule::Fixed(2);
        c.validate().unwrap();
        c.minibatch_size = 0;
        assert!(c.validate().unwrap_err().contains("num_minibatches"));
    }

    #[test]
    fn compiled_env_configs_equal_their_toml_files() {
        // The build-time JSON against the files read by the TOML path (an independent parser).
        for (id, text) in [
            (
                "CartPole-v1",
                include_str!("../../configs/CartPole-v1.toml"),
            ),
            (
                "Pendulum-v1",
                include_str!("../../configs/Pendulum-v1.toml"),
            ),
            (
                "MountainCarContinuous-v0",
                include_str!("../../configs/MountainCarContinuous-v0.toml"),
            ),
            (
                "SparseChain-v0",
                include_str!("../../configs/SparseChain-v0.toml"),
            ),
        ] {
            assert_eq!(
                PpoConfig::for_env(id),
                PpoConfig::default().merge_toml(text).unwrap(),
                "{id}"
            );
        }
        // The values the tuned CartPole defaults had before they moved into a file.
        let c = PpoConfig::for_env("CartPole-v1");
        assert_eq!(
            (
                c.num_envs,
                c.horizon,
                c.partial,
                c.update_epochs,
                c.num_minibatches
            ),
            (8, 32, PartialRule::Fixed(32), 20, 1)
        );
        assert_eq!((c.gamma, c.gae_lambda, c.learning_rate), (0.98, 0.8, 1e-3));
        assert!(!c.clip_vloss && c.total_steps == 100_000);
        assert_eq!(
            PpoConfig::for_env("Hopper-v5"),
            PpoConfig::preset(Preset::Cleanrl)
        );
    }

    #[test]
    fn validation_names_the_field() {
        let c = PpoConfig {
            partial: 200.into(),
            horizon: 128,
            ..PpoConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .contains("partial = 200 with T = 128")
        );
        let c = PpoConfig {
            learning_rate: f32::NAN,
            ..PpoConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("learning_rate"));
    }

    #[test]
    fn toml_merges_over_a_base_and_rejects_unknown_fields() {
        let c = PpoConfig::default()
            .merge_toml("horizon = 64\npartial = 32\nbootstrap = \"zero\"")
            .unwrap();
        assert_eq!(
            (c.horizon, c.partial, c.bootstrap),
            (64, PartialRule::Fixed(32), Bootstrap::Zero)
        );
        assert_eq!(c.num_envs, PpoConfig::default().num_envs);
        assert!(PpoConfig::default().merge_toml("horizn = 3").is_err());
        let o = PpoOverrides {
            partial: Some(16.into()),
            ..Default::default()
        };
        let mut c = PpoConfig::default();
        o.apply(&mut c);
        assert_eq!(c.partial, PartialRule::Fixed(16));
        assert_eq!(
            PpoConfig::default()
                .merge_toml("partial = \"auto\"\nauto_tau = 0.2")
                .unwrap()
                .partial,
            PartialRule::Auto
        );
        assert!(
            PpoConfig::default()
                .merge_toml("partial = \"half\"")
                .is_err()
        );
    }
}
