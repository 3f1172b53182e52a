//! The notebook's settings: persisted with eframe's storage natively and in the URL hash on
//! the web, so a link restores them.

use crate::gae::PartialRule;
use crate::ppo::{PpoConfig, PpoOverrides, Preset};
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
    /// The ε rule, as the config and `--partial` spell it: a fixed ε (the slider), `T`, or
    /// `auto` (chosen from the measured bias). Kept within T by [`PartialRule::clamped`].
    pub partial: PartialRule,
    /// τ of the `auto` rule.
    pub auto_tau: f32,
    pub gamma: f32,
    #[serde(alias = "lambda")]
    pub gae_lambda: f32,
    pub learning_rate: f32,
    pub ent_coef: f32,
    /// Bias plot on a log scale.
    pub log_scale: bool,
    /// The light theme (for a projector) instead of the dark one.
    pub light: bool,
    /// The guided lesson's step (1-based, see [`crate::app::lesson::STEPS`]); `None`: free
    /// exploration.
    pub lesson: Option<usize>,
}

impl Default for Settings {
    /// What a newcomer opens: CartPole with partial GAE (ε = 16 of its tuned T = 32, so the
    /// first run shows what the notebook is about), the lesson at its first step.
    fn default() -> Self {
        let mut s = Self::for_env("CartPole-v1", None, 1);
        s.partial = PartialRule::Fixed(s.horizon / 2);
        s.lesson = Some(1);
        s
    }
}

impl Settings {
    /// The defaults of `env_id` (or of a preset).
    pub fn for_env(env_id: &str, preset: Option<Preset>, seed: u64) -> Self {
        let c = PpoConfig::assemble(env_id, preset, None, &PpoOverrides::default())
            .expect("no TOML text, nothing to fail");
        Self {
            env_id: env_id.to_string(),
            preset,
            seed,
            horizon: c.horizon,
            partial: c.partial,
            auto_tau: c.auto_tau,
            gamma: c.gamma,
            gae_lambda: c.gae_lambda,
            learning_rate: c.learning_rate,
            ent_coef: c.ent_coef,
            log_scale: false,
            light: false,
            lesson: None,
        }
    }

    /// The run these settings describe (through [`PpoConfig::assemble`], as `pgae train`
    /// resolves its flags). The app trains until paused (no step budget).
    pub fn run_config(&self) -> RunConfig {
        let horizon = self.horizon.max(1);
        let overrides = PpoOverrides {
            seed: Some(self.seed),
            horizon: Some(horizon),
            partial: Some(self.partial.clamped(horizon)),
            auto_tau: Some(self.auto_tau),
            gamma: Some(self.gamma),
            gae_lambda: Some(self.gae_lambda),
            learning_rate: Some(self.learning_rate),
            ent_coef: Some(self.ent_coef),
            total_steps: Some(1_000_000_000),
            // Annealing towards a billion steps would freeze the learning rate: keep it constant.
            anneal_lr: Some(false),
            // microRTS in the notebook: 4 games (the preset's 24 make an update of minutes on a
            // CPU; the notebook has no N control).
            num_envs: self.env_id.starts_with("MicroRTS-").then_some(4),
            ..Default::default()
        };
        let c = PpoConfig::assemble(&self.env_id, self.preset, None, &overrides)
            .expect("no TOML text, nothing to fail");
        RunConfig::new(&self.env_id, c)
    }

    /// The controls set to what `run` trains with (a run opened from its checkpoint), so the
    /// sliders show it and move it from there. `preset` is kept (a run does not record which
    /// preset it came from); "Restart" then starts a new run from these settings.
    pub fn follow_run(&mut self, run: &RunConfig) {
        let c = &run.ppo;
        self.env_id = run.env_id.clone();
        self.seed = c.seed;
        self.horizon = c.horizon;
        self.partial = c.partial;
        self.auto_tau = c.auto_tau;
        self.gamma = c.gamma;
        self.gae_lambda = c.gae_lambda;
        self.learning_rate = c.learning_rate;
        self.ent_coef = c.ent_coef;
    }

    /// `#env=CartPole-v1&horizon=32&partial=16&gamma=0.98&gae_lambda=0.8&seed=1&preset=paper`
    /// (the names of the config fields and flags; `partial=auto&auto_tau=0.1` for `auto`).
    pub fn to_hash(&self) -> String {
        let partial = match self.partial {
            PartialRule::Auto => format!("auto&auto_tau={}", self.auto_tau),
            rule => rule.to_string(),
        };
        let mut s = format!(
            "env={}&horizon={}&partial={partial}&gamma={}&gae_lambda={}&seed={}",
            self.env_id, self.horizon, self.gamma, self.gae_lambda, self.seed
        );
        if let Some(p) = self.preset {
            s.push_str(&format!("&preset={p}"));
        }
        if let Some(n) = self.lesson {
            s.push_str(&format!("&lesson={n}"));
        }
        if self.light {
            s.push_str("&theme=light");
        }
        s
    }

    /// Reads a hash written by [`Settings::to_hash`] (with or without the leading `#`; the
    /// older keys `T` and `eps` too). Unknown keys and bad values are skipped, and the result
    /// is made consistent (ε ≤ T).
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
        if !crate::env::is_choice(&env) {
            return None;
        }
        let preset = kv.get("preset").and_then(|p| p.parse().ok());
        let seed = kv.get("seed").and_then(|s| s.parse().ok()).unwrap_or(1);
        let mut s = Self::for_env(&env, preset, seed);
        let num = |k: &str| kv.get(k).and_then(|v| v.parse::<f64>().ok());
        let either = |a: &str, b: &str| num(a).or_else(|| num(b));
        if let Some(t) = either("horizon", "T").filter(|t| *t >= 1.0 && *t <= 65536.0) {
            s.horizon = t as usize;
        }
        // `--partial`'s own parser (a number, `T` or `auto`); ε = 0 is skipped.
        if let Some(rule) = (kv.get("partial").or_else(|| kv.get("eps")))
            .and_then(|v| v.parse::<PartialRule>().ok())
            .filter(|r| *r != PartialRule::Fixed(0))
        {
            s.partial = rule;
        }
        if let Some(t) = num("auto_tau").filter(|t| *t >= 0.0 && t.is_finite()) {
            s.auto_tau = t as f32;
        }
        s.partial = s.partial.clamped(s.horizon);
        if let Some(g) = num("gamma").filter(|g| (0.0..=1.0).contains(g)) {
            s.gamma = g as f32;
        }
        if let Some(l) = either("gae_lambda", "lambda").filter(|l| (0.0..=1.0).contains(l)) {
            s.gae_lambda = l as f32;
        }
        s.light = kv.get("theme").is_some_and(|t| t == "light");
        s.lesson = kv
            .get("lesson")
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|n| crate::app::lesson::step(*n).is_some());
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::Settings;
    use crate::gae::PartialRule;
    use crate::ppo::Preset;

    #[test]
    fn hash_round_trips_and_enforces_eps_le_t() {
        let mut s = Settings::for_env("Pendulum-v1", Some(Preset::Paper), 7);
        s.horizon = 100;
        s.partial = 40.into();
        s.gamma = 0.97;
        let back = Settings::from_hash(&format!("#{}", s.to_hash())).unwrap();
        assert_eq!(back, s);
        let clamped = Settings::from_hash("env=CartPole-v1&T=10&eps=50").unwrap();
        assert_eq!((clamped.horizon, clamped.partial), (10, 10.into()));
        let named = Settings::from_hash("env=CartPole-v1&horizon=20&partial=5").unwrap();
        assert_eq!((named.horizon, named.partial), (20, 5.into()));
        let full = Settings::from_hash("env=CartPole-v1&horizon=20&partial=T").unwrap();
        assert_eq!(full.partial, PartialRule::Full);
        assert_eq!(full.run_config().ppo.partial, 20);
        let mut a = Settings::for_env("CartPole-v1", None, 2);
        a.partial = PartialRule::Auto;
        a.auto_tau = 0.25;
        assert!(a.to_hash().contains("partial=auto&auto_tau=0.25"));
        assert_eq!(Settings::from_hash(&a.to_hash()).unwrap(), a);
        assert_eq!(a.run_config().ppo.partial, PartialRule::Auto);
        assert!(Settings::from_hash("env=NoSuchEnv-v9").is_none());
        let linked = Settings::from_hash("#lesson=3&env=CartPole-v1&horizon=16").unwrap();
        assert_eq!(linked.lesson, Some(3));
        assert!(linked.to_hash().ends_with("&lesson=3"));
        assert_eq!(Settings::from_hash(&linked.to_hash()).unwrap(), linked);
        assert_eq!(
            Settings::from_hash("env=CartPole-v1&lesson=99")
                .unwrap()
                .lesson,
            None
        );
        assert!(Settings::from_hash("").is_none());
        let bad = Settings::from_hash("env=CartPole-v1&gamma=7&T=abc").unwrap();
        assert_eq!(bad, Settings::for_env("CartPole-v1", None, 1));
    }
}
