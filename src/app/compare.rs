//! Plain PPO and partial GAE trained side by side (the lesson's last step, "does it help?"):
//! two trainers on the notebook's environment, seed, T, γ, λ and learning rate, with the
//! environment's tuned budget, one with ε = T and one with the notebook's ε (T/2 where the
//! notebook trains plain PPO), each folded into its own [`LiveState`]. Natively each trains on
//! its own thread; in the page the frame loop steps both. Neither writes a checkpoint.
//!
//! One seed is a demonstration, not a result: the cell says so, with the declared studies.

use super::live::LiveState;
use super::plot_style::num;
use super::runner::Runner;
use super::settings::Settings;
use crate::gae::PartialRule;
use crate::ppo::{PpoConfig, PpoOverrides};
use crate::trainer::RunConfig;
use std::time::Duration;

/// One of the two runs.
pub struct Arm {
    /// "plain PPO" or "partial GAE".
    pub name: &'static str,
    pub config: RunConfig,
    /// The notebook's preset (for [`Arm::command`]); `None`: the environment's tuned defaults.
    pub preset: Option<crate::ppo::Preset>,
    pub runner: Runner,
    pub live: LiveState,
}

impl Arm {
    /// Env steps trained so far, out of the budget.
    pub fn progress(&self) -> (u64, u64) {
        (self.live.global_step, self.config.ppo.total_steps as u64)
    }

    pub fn done(&self) -> bool {
        self.live.finished || self.live.global_step >= self.config.ppo.total_steps as u64
    }

    /// Mean |B_t| over the window positions this arm trains on in every window (before its
    /// ε; all of them for plain PPO), weighted by samples, and the samples behind it.
    pub fn trained_bias(&self) -> Option<(f64, u64)> {
        let b = self.live.bias.as_ref()?;
        let split = match self.config.ppo.partial {
            PartialRule::Fixed(e) => e,
            PartialRule::Full | PartialRule::Auto => b.horizon(),
        };
        let ((mean, n), _) = b.mean_abs_split(split);
        mean.map(|m| (m, n))
    }

    /// The `pgae train` command that trains this arm (its run folder then holds the same
    /// numbers a second time, seed for seed).
    pub fn command(&self) -> String {
        let c = &self.config.ppo;
        let partial = match c.partial {
            PartialRule::Fixed(e) if e == c.horizon => "T".to_string(),
            PartialRule::Auto => format!("auto --auto-tau {}", c.auto_tau),
            other => other.to_string(),
        };
        format!(
            "pgae train --env {}{} --seed {} --horizon {} --partial {partial} --gamma {} --gae-lambda {} --learning-rate {} --ent-coef {}",
            self.config.env_id,
            self.preset
                .map(|p| format!(" --preset {p}"))
                .unwrap_or_default(),
            c.seed,
            c.horizon,
            c.gamma,
            c.gae_lambda,
            c.learning_rate,
            c.ent_coef,
        )
    }
}

/// The two runs, plain PPO first.
pub struct Comparison {
    pub arms: [Arm; 2],
}

/// The two configurations of a comparison of `settings`: the notebook's run with the
/// environment's tuned budget and learning-rate schedule (the notebook itself trains without
/// end at a constant rate), once with ε = T and once with ε < T.
pub fn configs(settings: &Settings) -> [RunConfig; 2] {
    let tuned = PpoConfig::base(&settings.env_id, settings.preset);
    let mut run = settings.run_config();
    run.ppo = run.ppo.with(&PpoOverrides {
        total_steps: Some(tuned.total_steps),
        anneal_lr: Some(tuned.anneal_lr),
        ..Default::default()
    });
    let horizon = run.ppo.horizon;
    let partial = match settings.partial.clamped(horizon) {
        PartialRule::Fixed(e) if e < horizon => PartialRule::Fixed(e),
        PartialRule::Auto => PartialRule::Auto,
        _ => PartialRule::Fixed((horizon / 2).max(1)),
    };
    let arm = |p: PartialRule| {
        let mut r = run.clone();
        r.ppo = r.ppo.with(&PpoOverrides {
            partial: Some(p),
            ..Default::default()
        });
        r
    };
    [arm(PartialRule::Full), arm(partial)]
}

impl Comparison {
    /// Starts both runs of `settings` ([`configs`]).
    pub fn start(settings: &Settings) -> Self {
        let [plain, partial] = configs(settings);
        let arm = |name, config: RunConfig| Arm {
            name,
            runner: Runner::start_unsaved(config.clone()),
            config,
            preset: settings.preset,
            live: LiveState::new(),
        };
        Self {
            arms: [arm("plain PPO", plain), arm("partial GAE", partial)],
        }
    }

    /// Folds what both trainers reported; in the page, first trains each for `budget` (a
    /// finished one no more).
    pub fn poll(&mut self, budget: Duration) {
        for a in &mut self.arms {
            if !a.done() {
                a.runner.frame_step(budget);
            }
            let events = a.runner.poll();
            a.live.apply(events);
        }
    }

    pub fn done(&self) -> bool {
        self.arms.iter().all(Arm::done)
    }

    /// Why a trainer stopped, if one did (named by its arm).
    pub fn error(&self) -> Option<String> {
        self.arms.iter().find_map(|a| {
            a.runner
                .error()
                .or_else(|| a.live.failed.clone())
                .map(|e| format!("{}: {e}", a.name))
        })
    }

    /// What the two runs show so far, in words, with the caveat that one seed carries.
    pub fn summary(&self) -> String {
        let [p, q] = &self.arms;
        let ret = |a: &Arm| a.live.mean_return_last20();
        let steps = p.live.global_step.min(q.live.global_step);
        let mut s = match (ret(p), ret(q)) {
            (Some(a), Some(b)) => format!(
                "After {steps} env steps each{}: the mean return of the last 20 episodes is {a:.1} with plain PPO and {b:.1} with partial GAE ({:+.1}).",
                if self.done() {
                    " (both budgets spent)"
                } else {
                    ""
                },
                b - a
            ),
            _ => "Waiting for both runs' first episodes…".to_string(),
        };
        if let (Some((a, _)), Some((b, _))) = (p.trained_bias(), q.trained_bias()) {
            // Four significant digits: with a value bootstrap the bias can be far below 0.001.
            s.push_str(&format!(
                " Mean |B_t| over the positions each trains on: {} (plain PPO, all T) and {} (partial GAE, before ε).",
                num(a),
                num(b)
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_arms_differ_in_eps_only_and_spend_the_tuned_budget() {
        let s = Settings::default();
        let [plain, partial] = configs(&s);
        let tuned = PpoConfig::base(&s.env_id, s.preset);
        assert_eq!(plain.ppo.partial, PartialRule::Fixed(plain.ppo.horizon));
        assert_eq!(partial.ppo.partial, s.partial);
        assert_eq!(plain.ppo.total_steps, tuned.total_steps);
        assert_eq!(plain.ppo.anneal_lr, tuned.anneal_lr);
        // Everything else is the same run.
        let mut p = partial.ppo.clone();
        p.partial = plain.ppo.partial;
        assert_eq!(p, plain.ppo);
        assert_eq!(plain.env_id, partial.env_id);
        // The notebook on plain PPO: the partial arm takes T/2.
        let s = Settings {
            partial: PartialRule::Full,
            ..Default::default()
        };
        let [_, half] = configs(&s);
        assert_eq!(half.ppo.partial, PartialRule::Fixed(s.horizon / 2));
    }
}
