//! Step 1 of Algorithm 1: collect. Every env whose window is not full takes one step with
//! an action sampled from the current policy; the step goes into its ring buffer.

use super::{TrainError, Trainer};
use crate::env::Space;
use crate::events::{EpisodeEvent, Event, Outcome};
use crate::gae::GaeError;
use crate::ppo::RolloutBuffer;
use crate::ppo::buffer::Sample;
use web_time::Instant;

impl Trainer {
    /// Continuous actions are clipped to the space's bounds for the env (CleanRL's
    /// ClipAction); the buffer keeps the sampled action for the log-prob.
    pub(super) fn action_for_env(&self, raw: &[f32]) -> Vec<f32> {
        match &self.envs.spec().action_space {
            Space::Box { low, high } => raw
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let j = i % low.len();
                    a.clamp(low[j], high[j])
                })
                .collect(),
            Space::Discrete(_) | Space::MultiDiscrete(_) => raw.to_vec(),
        }
    }

    /// Every env's action mask for its current observation (`num_envs × mask_dim` bytes, 1
    /// valid); empty when the policy takes no masks.
    pub(super) fn current_masks(&self) -> Result<Vec<u8>, TrainError> {
        let md = self.agent.mask_dim();
        let n = self.config().num_envs;
        let mut out = Vec::with_capacity(n * md);
        if md == 0 {
            return Ok(out);
        }
        for i in 0..n {
            let m = self
                .envs
                .action_mask(i)
                .filter(|m| m.len() == md)
                .ok_or_else(|| {
                    TrainError::Config(format!(
                        "{} gives no action mask of {md} entries per step, which its masked \
                     policy needs",
                        self.envs.spec().id
                    ))
                })?;
            RolloutBuffer::push_mask(&mut out, m);
        }
        Ok(out)
    }

    /// One step of every env whose window still needs steps.
    pub(super) fn collect_step(&mut self) -> Result<(), TrainError> {
        self.boundary = false;
        let n = self.config().num_envs;
        let d = self.envs.obs_dim();
        let a = self.agent.act_dim();
        let active = self.state.buffer.needs_steps();
        let md = self.agent.mask_dim();
        let masks = self.current_masks()?;
        let t0 = Instant::now();
        let (actions, logprobs) = self.agent.act(
            &self.state.obs,
            (md > 0).then_some(&masks[..]),
            &mut self.state.rng,
            false,
        );
        let t1 = Instant::now();
        let env_actions = self.action_for_env(&actions);
        let step = self.envs.step(&env_actions, Some(&active))?;
        let mut next_obs = step.obs.to_vec();
        let mut final_obs = step.final_obs.to_vec();
        let reward = step.reward.to_vec();
        let terminated = step.terminated.to_vec();
        let truncated = step.truncated.to_vec();
        let terms = step.reward_terms.to_vec();
        let t2 = Instant::now();
        let names = self.envs.reward_term_names();
        let k = names.len();
        let win_loss = crate::env::win_loss_term(names);
        let s = &mut self.state;
        if let Some(i) = (0..n).find(|&i| active[i] && !reward[i].is_finite()) {
            return Err(TrainError::NonFinite(GaeError::NonFinite {
                name: "reward",
                index: i,
                value: reward[i] as f32,
            }));
        }
        let done: Vec<bool> = (0..n).map(|i| terminated[i] || truncated[i]).collect();
        let norm_reward = s.rew_norm.step(&reward, &done, &active);
        // Observation statistics see every new observation of the active envs.
        let mut fresh = Vec::with_capacity(n * d);
        for i in (0..n).filter(|&i| active[i]) {
            fresh.extend_from_slice(&next_obs[i * d..(i + 1) * d]);
        }
        s.obs_norm.update(&fresh);
        s.obs_norm.apply(&mut next_obs);
        s.obs_norm.apply(&mut final_obs);
        let mut finished = Vec::new();
        for i in (0..n).filter(|&i| active[i]) {
            s.buffer.push(
                i,
                Sample {
                    obs: &s.obs[i * d..(i + 1) * d],
                    action: &actions[i * a..(i + 1) * a],
                    logprob: logprobs[i],
                    reward: norm_reward[i],
                    raw_reward: reward[i],
                    terminated: terminated[i],
                    truncated: truncated[i],
                    final_obs: &final_obs[i * d..(i + 1) * d],
                    step_index: s.global_step,
                    mask: &masks[i * md..(i + 1) * md],
                },
            );
            s.global_step += 1;
            s.ep_return[i] += reward[i];
            s.ep_len[i] += 1;
            for j in 0..k {
                s.ep_terms[i * k + j] += terms[i * k + j];
            }
            if done[i] {
                let sums = &mut s.ep_terms[i * k..(i + 1) * k];
                let outcome = win_loss.map(|j| Outcome::from_win_loss(sums[j]));
                let ep_terms: Vec<(String, f64)> = names
                    .iter()
                    .zip(sums.iter())
                    .map(|(n, v)| (n.to_string(), *v))
                    .collect();
                sums.fill(0.0);
                if let Some(o) = outcome {
                    s.outcomes.push_back(o);
                    if s.outcomes.len() > 100 {
                        s.outcomes.pop_front();
                    }
                }
                s.episodes += 1;
                s.returns.push_back(s.ep_return[i]);
                if s.returns.len() > 100 {
                    s.returns.pop_front();
                }
                finished.push(EpisodeEvent {
                    env: i,
                    episode_return: s.ep_return[i],
                    length: s.ep_len[i],
                    global_step: s.global_step,
                    truncated: truncated[i] && !terminated[i],
                    reward_terms: ep_terms,
                    outcome,
                });
                s.ep_return[i] = 0.0;
                s.ep_len[i] = 0;
            }
            s.obs[i * d..(i + 1) * d].copy_from_slice(&next_obs[i * d..(i + 1) * d]);
        }
        s.timings.inference_s += (t1 - t0).as_secs_f64();
        s.timings.env_s += (t2 - t1).as_secs_f64();
        let frame = active[0] && {
            s.env0_steps += 1;
            self.render_every > 0 && s.env0_steps.is_multiple_of(self.render_every)
        };
        for ep in finished {
            self.emit(Event::Episode(ep));
        }
        if frame && let Some(state) = self.envs.envs()[0].render_state() {
            self.emit(Event::Frame {
                global_step: self.state.global_step,
                state,
            });
        }
        Ok(())
    }
}
