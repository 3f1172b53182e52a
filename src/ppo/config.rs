//! PPO hyperparameters. One list of fields, with doc comments that are also the CLI help
//! (`pgae train --help`), produces [`PpoConfig`] (TOML-loadable) and [`PpoOverrides`] (every
//! field as an optional `--flag`), so the two can never drift apart.

use crate::gae::{self, Bootstrap, GaeParams};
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

        /// [`PpoConfig`] with every field optional: what a command line or a UI changes.
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(not(target_arch = "wasm32"), derive(clap::Args))]
        pub struct PpoOverrides {
            $(
                $(#[doc = $doc])*
                #[cfg_attr(not(target_arch = "wasm32"), arg(long, help_heading = "Hyperparameters"))]
                pub $name: Option<$ty>,
            )*
        }

        impl PpoOverrides {
            /// Writes every field that is set into `config`.
            pub fn apply(&self, config: &mut PpoConfig) {
                $( if let Some(v) = &self.$name { config.$name = v.clone(); } )*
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
    /// plain PPO.
    partial: usize = 128,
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
    /// Minibatches per epoch.
    num_minibatches: usize = 32,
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
    /// Seed of the run (networks, sampling, environments).
    seed: u64 = 1,
}

/// Named hyperparameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(not(target_arch = "wasm32"), derive(clap::ValueEnum))]
pub enum Preset {
    /// The paper's MuJoCo setting: γ 0.99, λ 0.95, clip 0.2, vf 1, lr 2.5e-4, 32 envs,
    /// 2 epochs, 64 hidden, no value clipping, no advantage normalization, T = 512, ε = 256.
    Paper,
    /// CleanRL's `ppo_continuous_action.py` defaults.
    Cleanrl,
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Preset::Paper => "paper",
            Preset::Cleanrl => "cleanrl",
        })
    }
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Preset::Paper),
            "cleanrl" => Ok(Preset::Cleanrl),
            _ => Err(format!("unknown preset `{s}`: use `paper` or `cleanrl`")),
        }
    }
}

impl PpoConfig {
    pub fn preset(p: Preset) -> Self {
        match p {
            Preset::Paper => PpoConfig {
                num_envs: 32,
                horizon: 512,
                partial: 256,
                gamma: 0.99,
                gae_lambda: 0.95,
                bootstrap: Bootstrap::Zero,
                learning_rate: 2.5e-4,
                anneal_lr: false,
                update_epochs: 2,
                num_minibatches: 32,
                clip_coef: 0.2,
                clip_vloss: false,
                vf_coef: 1.0,
                ent_coef: 0.0,
                max_grad_norm: 0.5,
                norm_adv: false,
                hidden: 64,
                layers: 2,
                noisy: true,
                norm_obs: false,
                norm_reward: false,
                recompute_logprob: false,
                total_steps: 1_000_000,
                seed: 1,
            },
            Preset::Cleanrl => PpoConfig {
                num_envs: 1,
                horizon: 2048,
                partial: 2048,
                gamma: 0.99,
                gae_lambda: 0.95,
                bootstrap: Bootstrap::Value,
                learning_rate: 3e-4,
                anneal_lr: true,
                update_epochs: 10,
                num_minibatches: 32,
                clip_coef: 0.2,
                clip_vloss: true,
                vf_coef: 0.5,
                ent_coef: 0.0,
                max_grad_norm: 0.5,
                norm_adv: true,
                hidden: 64,
                layers: 2,
                noisy: false,
                norm_obs: true,
                norm_reward: true,
                recompute_logprob: false,
                total_steps: 1_000_000,
                seed: 1,
            },
        }
    }

    /// Hyperparameters tuned for one environment (as RL Zoo keeps per-env files), used when no
    /// preset is given.
    pub fn for_env(id: &str) -> Self {
        match id {
            // RL Zoo's CartPole-v1 PPO (8 envs × 32 steps, γ 0.98, λ 0.8, 20 epochs).
            "CartPole-v1" => PpoConfig {
                num_envs: 8,
                horizon: 32,
                partial: 32,
                gamma: 0.98,
                gae_lambda: 0.8,
                learning_rate: 1e-3,
                update_epochs: 20,
                num_minibatches: 1,
                ent_coef: 0.0,
                clip_vloss: false,
                total_steps: 100_000,
                ..PpoConfig::default()
            },
            "Pendulum-v1" => PpoConfig {
                num_envs: 4,
                horizon: 512,
                partial: 512,
                gamma: 0.9,
                gae_lambda: 0.95,
                learning_rate: 1e-3,
                update_epochs: 10,
                num_minibatches: 8,
                norm_obs: true,
                norm_reward: true,
                total_steps: 200_000,
                ..PpoConfig::default()
            },
            "MountainCarContinuous-v0" => PpoConfig {
                num_envs: 8,
                horizon: 256,
                partial: 256,
                gamma: 0.999,
                gae_lambda: 0.9,
                learning_rate: 1e-3,
                update_epochs: 10,
                num_minibatches: 8,
                ent_coef: 0.005,
                norm_obs: true,
                norm_reward: true,
                total_steps: 200_000,
                ..PpoConfig::default()
            },
            "SparseChain-v0" => PpoConfig {
                num_envs: 8,
                horizon: 256,
                partial: 128,
                gamma: 0.999,
                gae_lambda: 0.95,
                learning_rate: 1e-3,
                update_epochs: 4,
                num_minibatches: 4,
                ent_coef: 0.01,
                total_steps: 300_000,
                ..PpoConfig::default()
            },
            _ => PpoConfig {
                norm_obs: true,
                norm_reward: true,
                ..PpoConfig::preset(Preset::Cleanrl)
            },
        }
    }

    pub fn gae_params(&self) -> GaeParams {
        GaeParams {
            gamma: self.gamma,
            lambda: self.gae_lambda,
            bootstrap: self.bootstrap,
        }
    }

    /// Every bound a run relies on; the message names the field to change.
    pub fn validate(&self) -> Result<(), String> {
        gae::validate_window(self.horizon, self.partial).map_err(|e| e.to_string())?;
        self.gae_params().validate().map_err(|e| e.to_string())?;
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
        if self.num_minibatches > self.num_envs * self.partial {
            return Err(format!(
                "num_minibatches = {} is larger than the smallest batch (num_envs × ε = {}); lower --num-minibatches",
                self.num_minibatches,
                self.num_envs * self.partial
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

    /// Reads a TOML file of fields (any subset; the rest keep `self`'s values).
    pub fn merge_toml(&self, text: &str) -> Result<Self, String> {
        let table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let mut base = toml::Table::try_from(self).map_err(|e| e.to_string())?;
        for (k, v) in table {
            base.insert(k, v);
        }
        toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_preset_is_the_papers_setting() {
        let p = PpoConfig::preset(Preset::Paper);
        assert_eq!(
            (p.horizon, p.partial, p.num_envs, p.update_epochs, p.hidden),
            (512, 256, 32, 2, 64)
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
        for e in crate::env::registry() {
            PpoConfig::for_env(e.id).validate().unwrap();
        }
    }

    #[test]
    fn validation_names_the_field() {
        let c = PpoConfig {
            partial: 200,
            horizon: 128,
            ..PpoConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .contains("epsilon = 200 with T = 128")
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
            (64, 32, Bootstrap::Zero)
        );
        assert_eq!(c.num_envs, PpoConfig::default().num_envs);
        assert!(PpoConfig::default().merge_toml("horizn = 3").is_err());
        let o = PpoOverrides {
            partial: Some(16),
            ..Default::default()
        };
        let mut c = PpoConfig::default();
        o.apply(&mut c);
        assert_eq!(c.partial, 16);
    }
}
