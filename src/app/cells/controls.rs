//! Cell 2: the controls. T, ε, γ, λ, learning rate and entropy coefficient go to the running
//! trainer as commands (they apply at the next rollout boundary, and the cell shows when);
//! environment, preset and seed start a new run.

use super::{Cell, CellCtx};
use crate::app::Request;
use crate::app::settings::Settings;
use crate::events::Command;
use crate::gae::PartialRule;
use crate::ppo::{PpoOverrides, Preset};

/// Slider labels (also their accessibility names, which the UI tests use).
pub const T_LABEL: &str = "T (rollout length)";
pub const EPS_LABEL: &str = "ε (samples used)";

#[derive(Default)]
pub struct ControlsCell {
    /// Command ids sent from this cell, newest last, with what they were.
    sent: Vec<(u64, String)>,
    /// Environment, preset and seed being edited (applied by "Restart").
    draft: Option<(String, Option<Preset>, u64)>,
    /// Why the last edit of ε was changed by the widget.
    eps_note: Option<String>,
    /// The slider's ε while `auto` is on (what turning `auto` off goes back to): widget
    /// state, not a setting.
    slider_partial: Option<usize>,
}

const TEXT: &str = "T, ε, γ, λ, the learning rate and the entropy coefficient change the running trainer: each change is a command that takes effect at the next rollout boundary (the status line below says when it was applied, or why it was refused). Environment, preset and seed start a new run.";

impl ControlsCell {
    fn send(&mut self, cx: &mut CellCtx, c: Command, what: String) {
        let id = cx.runner.send(c);
        self.sent.push((id, what));
        if self.sent.len() > 8 {
            self.sent.remove(0);
        }
    }
}

/// Sends a value when the user let go of the widget (not on every pixel of a drag).
fn released(r: &egui::Response) -> bool {
    r.drag_stopped() || (r.changed() && !r.dragged())
}

/// A live field's slider let go: a `Command::Set` of that one field (`set` writes it into
/// the overrides), acknowledged as `shown(value)`.
fn live<T: Copy>(
    r: &egui::Response,
    sends: &mut Vec<(Command, String)>,
    value: T,
    set: impl Fn(&mut PpoOverrides, T),
    shown: impl Fn(T) -> String,
) {
    if released(r) {
        let mut o = PpoOverrides::default();
        set(&mut o, value);
        sends.push((Command::Set(o), shown(value)));
    }
}

impl Cell for ControlsCell {
    fn id(&self) -> &'static str {
        "controls"
    }
    fn title(&self) -> &'static str {
        "2 · Controls"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        let (mut env, mut preset, mut seed) = self.draft.clone().unwrap_or_else(|| {
            (
                cx.settings.env_id.clone(),
                cx.settings.preset,
                cx.settings.seed,
            )
        });
        super::controls_row(ui, |ui| {
            ui.label("environment");
            egui::ComboBox::from_id_salt("env")
                .selected_text(env.clone())
                .show_ui(ui, |ui| {
                    for (id, summary) in crate::env::choices() {
                        ui.selectable_value(&mut env, id.clone(), id)
                            .on_hover_text(summary);
                    }
                });
            ui.label("preset");
            let name = |p: Option<Preset>| match p {
                None => "tuned for the env".to_string(),
                Some(p) => p.to_string(),
            };
            egui::ComboBox::from_id_salt("preset")
                .selected_text(name(preset))
                .show_ui(ui, |ui| {
                    for p in [None, Some(Preset::Paper), Some(Preset::Cleanrl)] {
                        ui.selectable_value(&mut preset, p, name(p));
                    }
                });
            ui.label("seed");
            ui.add(egui::DragValue::new(&mut seed));
            let changed = (env.as_str(), preset, seed)
                != (
                    cx.settings.env_id.as_str(),
                    cx.settings.preset,
                    cx.settings.seed,
                );
            if ui
                .add_enabled(changed, egui::Button::new("Restart with these"))
                .on_hover_text("start a new run: fresh networks and environments")
                .clicked()
            {
                *cx.settings = Settings::for_env(&env, preset, seed);
                cx.requests.push(Request::Restart);
                self.draft = None;
                self.sent.clear();
            } else {
                self.draft = changed.then(|| (env.clone(), preset, seed));
            }
        });
        #[cfg(target_arch = "wasm32")]
        ui.small("MuJoCo tasks (Hopper, Walker2d, HalfCheetah, Ant) need MuJoCo's native library and are offered only in the desktop app.");
        #[cfg(all(not(target_arch = "wasm32"), not(feature = "mujoco")))]
        ui.small("MuJoCo tasks appear here in a build with `--features mujoco`.");

        ui.separator();
        let s = &mut *cx.settings;
        let mut window_changed = false;
        let mut sends: Vec<(Command, String)> = Vec::new();
        ui.vertical(|ui| {
            let old = s.partial;
            let r = ui.add(
                egui::Slider::new(&mut s.horizon, 1..=2048)
                    .logarithmic(true)
                    .text(T_LABEL),
            );
            s.partial = old.clamped(s.horizon);
            if s.partial != old {
                self.eps_note = Some(format!(
                    "ε must not exceed T, so ε was lowered from {old} to {}",
                    s.partial
                ));
            }
            window_changed |= released(&r);
            ui.horizontal_wrapped(|ui| {
                let mut auto = s.partial == PartialRule::Auto;
                let mut eps = match s.partial {
                    PartialRule::Fixed(e) => e,
                    PartialRule::Full => s.horizon,
                    PartialRule::Auto => self.slider_partial.unwrap_or(s.horizon),
                }
                .clamp(1, s.horizon);
                let r = ui
                    .add_enabled(
                        !auto,
                        egui::Slider::new(&mut eps, 1..=s.horizon)
                            .logarithmic(true)
                            .text(EPS_LABEL),
                    )
                    .on_hover_text("1 ≤ ε ≤ T: the slider cannot go beyond T");
                if r.changed() {
                    self.eps_note = None;
                    s.partial = PartialRule::Fixed(eps);
                }
                window_changed |= released(&r);
                if ui
                    .checkbox(&mut auto, "auto")
                    .on_hover_text(
                        "choose ε after every update from the measured bias: the longest prefix \
                         of the window whose estimated |B_t| stays ≤ τ · std(Â)",
                    )
                    .changed()
                {
                    window_changed = true;
                    s.partial = if auto {
                        self.slider_partial = Some(eps);
                        PartialRule::Auto
                    } else {
                        PartialRule::Fixed(eps)
                    };
                }
            });
            if s.partial == PartialRule::Auto {
                let r = ui.add(
                    egui::Slider::new(&mut s.auto_tau, 0.0..=1.0)
                        .text("τ (auto: accepted |B_t| / std Â)"),
                );
                live(
                    &r,
                    &mut sends,
                    s.auto_tau,
                    |o, v| o.auto_tau = Some(v),
                    |v| format!("τ = {v}"),
                );
            }
            let r = ui.add(egui::Slider::new(&mut s.gamma, 0.8..=1.0).text("γ (discount)"));
            live(
                &r,
                &mut sends,
                s.gamma,
                |o, v| o.gamma = Some(v),
                |v| format!("γ = {v}"),
            );
            let r = ui.add(egui::Slider::new(&mut s.gae_lambda, 0.0..=1.0).text("λ (GAE)"));
            live(
                &r,
                &mut sends,
                s.gae_lambda,
                |o, v| o.gae_lambda = Some(v),
                |v| format!("λ = {v}"),
            );
            let r = ui.add(
                egui::Slider::new(&mut s.learning_rate, 1e-5..=1e-2)
                    .logarithmic(true)
                    .text("learning rate"),
            );
            live(
                &r,
                &mut sends,
                s.learning_rate,
                |o, v| o.learning_rate = Some(v),
                |v| format!("learning rate = {v:.2e}"),
            );
            let r = ui.add(egui::Slider::new(&mut s.ent_coef, 0.0..=0.1).text("entropy coef"));
            live(
                &r,
                &mut sends,
                s.ent_coef,
                |o, v| o.ent_coef = Some(v),
                |v| format!("entropy coef = {v}"),
            );
        });
        if window_changed {
            sends.push((
                Command::Set(PpoOverrides {
                    horizon: Some(s.horizon),
                    partial: Some(s.partial.clamped(s.horizon)),
                    ..Default::default()
                }),
                format!("T = {}, ε = {}", s.horizon, s.partial.clamped(s.horizon)),
            ));
        }
        if let Some(n) = &self.eps_note {
            ui.colored_label(ui.visuals().warn_fg_color, n);
        }
        for (c, what) in sends {
            self.send(cx, c, what);
        }

        ui.horizontal_wrapped(|ui| {
            let paused = cx
                .live
                .acks
                .values()
                .rev()
                .find(|a| {
                    matches!(
                        a.command,
                        Command::Pause | Command::Resume | Command::SingleStep
                    ) && a.result.is_ok()
                })
                .map(|a| !matches!(a.command, Command::Resume))
                .unwrap_or(false);
            if paused {
                if ui.button("▶ Resume").clicked() {
                    self.send(cx, Command::Resume, "resume".into());
                }
            } else if ui.button("‖ Pause").clicked() {
                self.send(cx, Command::Pause, "pause".into());
            }
            if ui
                .button("⇥ Step")
                .on_hover_text("run one iteration, then pause")
                .clicked()
            {
                self.send(cx, Command::SingleStep, "single step".into());
            }
            if ui
                .button("↺ Reset")
                .on_hover_text("fresh networks and environments, current settings")
                .clicked()
            {
                self.send(cx, Command::Reset, "reset".into());
            }
            if ui.button("⬇ Save checkpoint").clicked() {
                self.send(cx, Command::Save, "save".into());
            }
        });

        for (id, what) in self.sent.iter().rev().take(4) {
            let line = match cx.live.acks.get(id) {
                None => format!("{what}: waiting for the next rollout boundary…"),
                Some(a) => match &a.result {
                    Ok(()) => format!("{what}: applied at iteration {}", a.iteration),
                    Err(r) => format!("{what}: refused: {r}"),
                },
            };
            let refused = cx.live.acks.get(id).is_some_and(|a| a.result.is_err());
            if refused {
                ui.colored_label(ui.visuals().error_fg_color, line);
            } else {
                ui.small(line);
            }
        }
    }
}
