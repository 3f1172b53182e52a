//! Step 2 of Algorithm 1: estimate. With every env's window full (T steps, carried ones
//! first), as in CleanRL's GAE block but over windows that carry their tail:
//!
//! 1. V(s_t) of every sample under the current critic (carried samples too: their values
//!    are recomputed, not reused), V of the final observation of every time-limit
//!    truncation, and V(s_T) of each env's current observation for the window's last step;
//! 2. Â^T, the truncated GAE of each window (Eq. 13, `gae::truncated_gae_batch_into`);
//! 3. the split: env e trains on its first max(ε, last episode end + 1) steps (the ε rule),
//!    the rest stay in the ring as the start of the next window;
//! 4. the rollout is reported (and the run's bias tracker measures B_t of the episodes it
//!    completed), and the update starts over the used samples.

use super::update::{UpdateState, explained_variance, shuffle};
use super::{Phase, TrainError, Trainer};
use crate::events::{Event, RolloutEvent};
use crate::gae;
use crate::ppo::StepStats;
use web_time::Instant;

impl Trainer {
    pub(super) fn begin_update(&mut self) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let cfg = &self.state.run.ppo;
        let n = cfg.num_envs;
        let b = &self.state.buffer;

        // 1. Values.
        let value = self.agent.values(&b.obs);
        let (cells, final_obs) = b.final_observations();
        let mut final_value = vec![0.0f32; value.len()];
        for (&c, v) in cells.iter().zip(self.agent.values(&final_obs)) {
            final_value[c] = v;
        }
        let bootstrap = self.agent.values(&self.state.obs);
        let w = b.window(&value, &final_value, &bootstrap);

        // 2. Truncated GAE of every window.
        let mut adv = vec![0.0; n * cfg.horizon];
        gae::truncated_gae_batch_into(&cfg.gae_params(), n, &w.steps(), &mut adv).map_err(|e| {
            match e {
                // Rewards were checked as they came in: a non-finite value from finite
                // observations is the critic's.
                gae::GaeError::NonFinite { name, .. }
                    if name != "reward" && b.obs.iter().all(|x| x.is_finite()) =>
                {
                    TrainError::CriticNonFinite(e)
                }
                e => TrainError::NonFinite(e),
            }
        })?;

        // 3. Used and carried.
        let rule = &self.state.partial;
        let used: Vec<usize> = (0..n).map(|e| rule.used_len(w.done(e))).collect();
        let mut batch = b.train_batch(&used, &adv, &w.cols.value);
        if cfg.recompute_logprob {
            batch.old_logprob = self
                .agent
                .log_probs(&batch.obs, &batch.actions, &batch.masks);
        }
        let explained_variance = explained_variance(&batch.old_values, &batch.returns);

        // 4. Report, measure, start the update.
        let mut rollout = RolloutEvent {
            iteration: self.state.iteration,
            global_step: self.state.global_step,
            num_envs: n,
            horizon: cfg.horizon,
            partial: rule.partial(),
            gamma: cfg.gamma,
            gae_lambda: cfg.gae_lambda,
            bootstrap: cfg.bootstrap,
            raw_reward: w.raw_reward,
            reward: w.cols.reward,
            value: w.cols.value,
            next_value: w.cols.next_value,
            terminated: w.cols.terminated,
            truncated: w.cols.truncated,
            advantage: adv,
            used: used.clone(),
            step_index: w.step_index,
            env0_bias: vec![],
        };
        let gamma_lambda = cfg.gamma as f64 * cfg.gae_lambda as f64;
        let samples = self.state.bias.observe(&rollout);
        let (latest, recent) = self.state.bias.record(&samples, cfg.horizon, gamma_lambda);
        rollout.env0_bias = samples.into_iter().filter(|s| s.env == 0).collect();
        let frac = if cfg.anneal_lr {
            (1.0 - self.state.global_step as f64 / cfg.total_steps as f64).max(0.0) as f32
        } else {
            1.0
        };
        let lr = cfg.learning_rate * frac;
        self.state.timings.gae_s += t0.elapsed().as_secs_f64();
        self.emit(Event::Rollout(Box::new(rollout)));
        let mut perm: Vec<usize> = (0..batch.len()).collect();
        shuffle(&mut perm, &mut self.state.rng);
        self.phase = Phase::Update(Box::new(UpdateState {
            adv_std: std_dev(&batch.advantages),
            batch,
            used,
            epoch: 0,
            next: 0,
            perm,
            sums: StepStats::default(),
            steps: 0,
            explained_variance,
            lr,
            latest,
            recent,
        }));
        Ok(())
    }
}

/// Population standard deviation.
fn std_dev(x: &[f32]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let n = x.len() as f64;
    let m = x.iter().map(|v| *v as f64).sum::<f64>() / n;
    (x.iter().map(|v| (*v as f64 - m).powi(2)).sum::<f64>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::PpoConfig;
    use crate::trainer::RunConfig;

    /// A small CartPole trainer with every env's window collected (finite observations), whose
    /// critic has then diverged: the next step is the estimate, which meets V(s) = NaN.
    fn a_full_window_and_a_diverged_critic() -> Trainer {
        let mut cfg = PpoConfig::for_env("CartPole-v1");
        cfg.num_envs = 2;
        cfg.horizon = 16;
        cfg.partial = gae::PartialRule::Fixed(8);
        cfg.hidden = 8;
        let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
        while !t.state.buffer.all_full() {
            t.collect_step().unwrap();
        }
        assert!(t.state.buffer.obs.iter().all(|x| x.is_finite()));
        t.agent.diverge_critic_for_test();
        t
    }

    /// A critic that diverged (V(s) NaN from finite observations) is named as the networks',
    /// not the environment's: before, every non-finite number in the GAE's inputs was reported
    /// as "the environment returned a non-finite number".
    #[test]
    fn a_diverged_critic_is_named_not_the_environment() {
        let mut t = a_full_window_and_a_diverged_critic();
        assert!(t.agent.values(&t.state.obs).iter().all(|v| v.is_nan()));
        let e = t.begin_update().unwrap_err();
        assert!(matches!(e, TrainError::CriticNonFinite(_)), "{e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains("the critic's value estimate") && msg.contains("lower the learning rate"),
            "{msg}"
        );
        assert!(!msg.contains("environment"), "{msg}");
    }

    /// A trainer that stopped with an error still answers every command sent to it: `Reset`
    /// starts over and trains again, anything else is refused with the failure's reason.
    /// Before, commands sent after a failure were never answered (a UI waiting on one waited
    /// for good).
    #[test]
    fn a_failed_trainer_answers_every_command_and_reset_starts_over() {
        use crate::events::{Command, Event};
        use std::time::Duration;
        let mut t = a_full_window_and_a_diverged_critic();
        let slice = Duration::from_millis(20);
        assert!(matches!(
            t.step_for(slice),
            Err(TrainError::CriticNonFinite(_))
        ));
        let commands = t.commands();
        let set = commands.send(Command::Set(crate::ppo::PpoOverrides {
            learning_rate: Some(1e-4),
            ..Default::default()
        }));
        let pause = commands.send(Command::Pause);
        let reset = commands.send(Command::Reset);
        let after_reset = t.step_for(slice);
        let acks: Vec<_> = t
            .events()
            .drain()
            .into_iter()
            .filter_map(|e| match e {
                Event::Ack(a) => Some(a),
                _ => None,
            })
            .collect();
        let ids: Vec<u64> = acks.iter().map(|a| a.id).collect();
        assert_eq!(
            ids,
            [set, pause, reset],
            "each command answered once, in order"
        );
        for a in &acks[..2] {
            let why = a.result.as_ref().unwrap_err();
            assert!(
                why.contains("training stopped") && why.contains("send Reset"),
                "{why}"
            );
        }
        assert_eq!(acks[2].result, Ok(()));
        assert!(after_reset.is_ok(), "{after_reset:?}");
        assert!(t.failure().is_none());
        let until = std::time::Instant::now() + Duration::from_secs(60);
        while t.iteration() < 2 {
            t.step_for(slice).unwrap();
            assert!(
                std::time::Instant::now() < until,
                "no iteration after the reset"
            );
        }
    }
}
