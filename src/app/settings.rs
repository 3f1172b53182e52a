//! The notebook's settings: persisted with eframe's storage natively and in the URL hash on
//! the web, so a link restores them.

use crate::ppo::{PpoConfig, Preset};
use crate::trainer::RunConfig;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    pub env_id: String,
    /// `None`: the environment's tuned defaults.
    pub preset: Option<Preset>,
    pub seed: u64,
    pub horizon: usize,
    pub partial: usize,
    pub gamma: f32,
    pub lambda: f32,
    pub learning_rate: f32,
    pub ent_coef: f32,
    /// Bias plot on a log scale.
    pub log_scale: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self::for_env("CartPole-v1", None, 1)
    }
}

impl Settings {
    /// The defaults of `env_id` (or of a preset).
    pub fn for_env(env_id: &str, preset: Option<Preset>, seed: u64) -> Self {
        let c = match preset {
            Some(p) => PpoConfig::preset(p),
            None => PpoConfig::for_env(env_id),
        };
        Self {
            env_id: env_id.to_string(),
            preset,
            seed,
            horizon: c.horizon,
            partial: c.partial,
            gamma: c.gamma,
            lambda: c.gae_lambda,
            learning_rate: c.learning_rate,
            ent_coef: c.ent_coef,
            log_scale: false,
        }
    }

    /// The run these settings describe. The app trains until paused (no step budget).
    pub fn run_config(&self) -> RunConfig {
        let mut c = match self.preset {
            Some(p) => PpoConfig::preset(p),
            None => PpoConfig::for_env(&self.env_id),
        };
        c.seed = self.seed;
        c.horizon = self.horizon.max(1);
        c.partial = self.partial.clamp(1, c.horizon);
        c.gamma = self.gamma;
        c.gae_lambda = self.lambda;
        c.learning_rate = self.learning_rate;
        c.ent_coef = self.ent_coef;
        c.total_steps = 1_000_000_000;
        // Annealing towards a billion steps would freeze the learning rate: keep it constant.
        c.anneal_lr = false;
        RunConfig::new(&self.env_id, c)
    }

    /// `#env=CartPole-v1&T=32&eps=16&gamma=0.98&lambda=0.8&seed=1&preset=paper`.
    pub fn to_hash(&self) -> String {
        let mut s = format!(
            "env={}&T={}&eps={}&gamma={}&lambda={}&seed={}",
            self.env_id, self.horizon, self.partial, self.gamma, self.lambda, self.seed
        );
        if let Some(p) = self.preset {
            s.push_str(&format!("&preset={p}"));
        }
        s
    }

    /// Reads a hash written by [`Settings::to_hash`] (with or without the leading `#`).
    /// Unknown keys and bad values are skipped, and the result is made consistent (ε ≤ T).
    pub fn from_hash(hash: &str) -> Option<Self> {
        let hash = hash.trim_start_matches('#');
        if hash.is_empty() {
            return None;
        }
        let mut kv = std::collections::BTreeMap::new();
        for part in hash.split('&') {
            if let Some((k, v)) = part.split_once('=') {
                kv.insert(k.to_string(), v.to_string());
            }
        }
        let env = kv
            .get("env")
            .cloned()
            .unwrap_or_else(|| "CartPole-v1".into());
        if !crate::env::registry().iter().any(|e| e.id == env) {
            return None;
        }
        let preset = kv.get("preset").and_then(|p| p.parse().ok());
        let seed = kv.get("seed").and_then(|s| s.parse().ok()).unwrap_or(1);
        let mut s = Self::for_env(&env, preset, seed);
        let num = |k: &str| kv.get(k).and_then(|v| v.parse::<f64>().ok());
        if let Some(t) = num("T").filter(|t| *t >= 1.0 && *t <= 65536.0) {
            s.horizon = t as usize;
        }
        if let Some(e) = num("eps").filter(|e| *e >= 1.0) {
            s.partial = e as usize;
        }
        s.partial = s.partial.clamp(1, s.horizon);
        if let Some(g) = num("gamma").filter(|g| (0.0..=1.0).contains(g)) {
            s.gamma = g as f32;
        }
        if let Some(l) = num("lambda").filter(|l| (0.0..=1.0).contains(l)) {
            s.lambda = l as f32;
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::Settings;
    use crate::ppo::Preset;

    #[test]
    fn hash_round_trips_and_enforces_eps_le_t() {
        let mut s = Settings::for_env("Pendulum-v1", Some(Preset::Paper), 7);
        s.horizon = 100;
        s.partial = 40;
        s.gamma = 0.97;
        let back = Settings::from_hash(&format!("#{}", s.to_hash())).unwrap();
        assert_eq!(back, s);
        let clamped = Settings::from_hash("env=CartPole-v1&T=10&eps=50").unwrap();
        assert_eq!((clamped.horizon, clamped.partial), (10, 10));
        assert!(Settings::from_hash("env=NoSuchEnv-v9").is_none());
        assert!(Settings::from_hash("").is_none());
        let bad = Settings::from_hash("env=CartPole-v1&gamma=7&T=abc").unwrap();
        assert_eq!(bad, Settings::for_env("CartPole-v1", None, 1));
    }
}
