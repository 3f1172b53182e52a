//! Commands from a UI or a signal handler, validated and applied at a rollout boundary and
//! acknowledged with the iteration they apply from.

use super::{Phase, Trainer, partial_schedule};
use crate::events::{Ack, Command, Event};

/// The fields a run is built from, which a [`Command::Set`] cannot change.
const BUILT_FROM: [&str; 7] = [
    "num_envs",
    "hidden",
    "layers",
    "noisy",
    "norm_obs",
    "norm_reward",
    "seed",
];

impl Trainer {
    /// Validates and applies the queued commands, acknowledging each.
    pub(super) fn apply_commands(&mut self) -> Result<(), super::TrainError> {
        for (id, c) in self.commands.take() {
            let result = self.apply(&c);
            self.emit(Event::Ack(Ack {
                id,
                command: c,
                result,
                iteration: self.state.iteration,
            }));
        }
        Ok(())
    }

    /// After a failure every queued command is still answered: `Reset` starts over (fresh
    /// networks and environments, the current settings), anything else is refused with the
    /// failure's reason.
    pub(super) fn answer_after_failure(&mut self) {
        for (id, c) in self.commands.take() {
            let result = match (&c, &self.failure) {
                (_, None) => self.apply(&c),
                (Command::Reset, Some(_)) => self.reset().map_err(|e| e.to_string()),
                (_, Some(e)) => Err(format!(
                    "training stopped ({e}): send Reset to start over with the current settings"
                )),
            };
            self.emit(Event::Ack(Ack {
                id,
                command: c,
                result,
                iteration: self.state.iteration,
            }));
        }
    }

    fn apply(&mut self, c: &Command) -> Result<(), String> {
        let mut next = self.config().clone();
        match c {
            Command::Set(o) => {
                if let Some(f) = o.names().into_iter().find(|f| BUILT_FROM.contains(f)) {
                    return Err(format!(
                        "{f} cannot change during a run (the envs, networks or normalizers are \
                         built from it): start a new run with --{}",
                        f.replace('_', "-")
                    ));
                }
                next = next.with(o);
            }
            Command::Pause => {
                self.paused = true;
                return Ok(());
            }
            Command::Resume => {
                self.paused = false;
                self.pause_after_iteration = false;
                return Ok(());
            }
            Command::SingleStep => {
                self.paused = false;
                self.pause_after_iteration = true;
                return Ok(());
            }
            Command::Reset => return self.reset().map_err(|e| e.to_string()),
            Command::Save => return self.save_command(),
        }
        next.validate()?;
        // A live T is as bounded by this machine's memory as a new run's.
        if let Ok(kind) = super::action_kind(self.envs.spec()) {
            super::check_memory(&next, self.envs.obs_dim(), &kind).map_err(|e| e.to_string())?;
        }
        let cur = self.config().clone();
        if next.horizon != cur.horizon {
            let (b, dropped) = self.state.buffer.resized(next.horizon);
            self.state.buffer = b;
            if dropped > 0 {
                self.emit(Event::Warning(format!(
                    "T changed to {}: {dropped} carried samples did not fit and were dropped",
                    next.horizon
                )));
            }
        }
        if next.gamma != cur.gamma {
            self.state.rew_norm.gamma = next.gamma as f64;
        }
        let rule_changed = (
            next.horizon,
            next.partial,
            next.auto_tau,
            next.auto_min_partial,
        ) != (cur.horizon, cur.partial, cur.auto_tau, cur.auto_min_partial);
        if rule_changed {
            // A new T or rule starts the rule afresh; an `auto` rule whose τ changed keeps
            // its current ε as the starting point.
            let mut rule = partial_schedule(&next);
            let old = &self.state.partial;
            if old.rule == next.partial && next.horizon == cur.horizon {
                rule.partial = old.partial;
                rule.last = old.last.clone();
            }
            self.state.partial = rule;
        }
        self.state.run.ppo = next;
        if matches!(self.phase, Phase::Finished) && !self.budget_reached() {
            self.phase = Phase::Collect;
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), super::TrainError> {
        let run = self.state.run.clone();
        let fresh = Trainer::with_queues(run, self.commands.clone(), self.events.clone())?;
        let path = self.checkpoint_path.take();
        let render_every = self.render_every;
        *self = fresh;
        self.checkpoint_path = path;
        self.render_every = render_every;
        Ok(())
    }

    fn save_command(&mut self) -> Result<(), String> {
        let bytes = self.checkpoint_bytes().map_err(|e| e.to_string())?;
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(p) = self.checkpoint_path.clone() {
            super::write_atomic(&p, &bytes)
                .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
            self.emit(Event::Checkpoint {
                path: Some(p.display().to_string()),
                bytes: None,
            });
            return Ok(());
        }
        self.emit(Event::Checkpoint {
            path: None,
            bytes: Some(bytes),
        });
        Ok(())
    }
}
