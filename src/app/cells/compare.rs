//! Cell 7: plain PPO and partial GAE trained side by side ([`crate::app::compare`]), their
//! learning curves and measured |B_t| profiles overlaid, and the difference said with the
//! caveat one seed carries.

use super::{Cell, CellCtx};
use crate::app::Request;
use crate::app::compare::{self, Arm};
use crate::app::plot_style::{PARTIAL, PLAIN, by_position, hover};
use crate::events::Command;
use egui_plot::{Corner, Legend, Line, Plot, PlotPoints, Points, VLine};

pub struct CompareCell;

const TEXT: &str = "Does partial GAE help? Two runs of the notebook's settings train at once: same environment, seed, T, γ, λ and learning rate, the environment's tuned budget, one with ε = T (plain PPO, blue) and one with ε < T (partial GAE, vermillion: the notebook's ε, or T/2 when the notebook trains plain PPO). Their learning curves and their measured mean $|B_t|$ by position $t$ in the window are overlaid. The notebook's own run pauses meanwhile.";

/// What the demonstration can and cannot say (always on screen beside its numbers).
pub const CAVEAT: &str = "One seed is a demonstration, not a result: runs of one setting differ from seed to seed by more than partial GAE's effect, so this pair can come out either way. pgae's answer comes from declared studies (10 seeds a cell, a paired test fixed before the runs, Holm's correction): docs/results.md, \"Should I use partial GAE?\".";

/// Episode returns smoothed as the status line states them: the mean of the last 20.
fn smoothed(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut sum = 0.0;
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            sum += p[1];
            if i >= 20 {
                sum -= points[i - 20][1];
            }
            [p[0], sum / (i + 1).min(20) as f64]
        })
        .collect()
}

fn arm_label(a: &Arm) -> String {
    let c = &a.config.ppo;
    if c.partial == c.horizon {
        format!("{} (ε = T = {})", a.name, c.horizon)
    } else {
        format!("{} (ε = {} of T = {})", a.name, c.partial, c.horizon)
    }
}

fn colour(i: usize) -> egui::Color32 {
    if i == 0 { PLAIN } else { PARTIAL }
}

impl Cell for CompareCell {
    fn id(&self) -> &'static str {
        "compare"
    }
    fn title(&self) -> &'static str {
        "7 · Plain PPO and partial GAE, side by side"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        let Some(c) = cx.compare.as_ref() else {
            let [plain, partial] = compare::configs(cx.settings);
            ui.label(format!(
                "{} · seed {} · {} env steps each: plain PPO with ε = T = {}, partial GAE with ε = {}",
                plain.env_id,
                plain.ppo.seed,
                plain.ppo.total_steps,
                plain.ppo.horizon,
                partial.ppo.partial
            ));
            if ui
                .button("▶ Train both")
                .on_hover_text("starts the two runs; the notebook's own run pauses")
                .clicked()
            {
                cx.requests.push(Request::TrainBoth);
            }
            ui.weak(CAVEAT);
            return;
        };
        let mut stop = false;
        let mut again = false;
        for (i, a) in c.arms.iter().enumerate() {
            let (done, total) = a.progress();
            ui.add(
                egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                    .fill(colour(i).gamma_multiply(0.8))
                    .text(format!("{}: {done} of {total} env steps", arm_label(a))),
            );
        }
        ui.horizontal_wrapped(|ui| {
            stop = ui
                .button("■ Stop")
                .on_hover_text("ends both runs")
                .clicked();
            again = ui
                .button("⟲ Train both again")
                .on_hover_text("with the notebook's current settings")
                .clicked();
            if ui
                .button("▶ Resume the notebook's run")
                .on_hover_text("the run of cells 2–6, paused while the two train")
                .clicked()
            {
                cx.runner.send(Command::Resume);
            }
        });
        if let Some(e) = c.error() {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
        ui.label(c.summary());
        ui.label(egui::RichText::new(CAVEAT).italics());
        let w = ui.available_width();
        ui.small("Episode return (the mean of the last 20 episodes) over env steps");
        Plot::new("compare_returns")
            .width(w)
            .height(200.0)
            // Returns rise to the right: the lower right is where a curve is least.
            .legend(Legend::default().position(Corner::RightBottom))
            .x_axis_label("env steps")
            .y_axis_label("episode return")
            .label_formatter(hover("env step", "mean return of the last 20 episodes"))
            .allow_scroll(false)
            .show(ui, |p| {
                for (i, a) in c.arms.iter().enumerate() {
                    let s = &a.live.curves["episode return"];
                    p.line(
                        Line::new(arm_label(a), PlotPoints::from(smoothed(&s.points)))
                            .color(colour(i))
                            .width(2.0),
                    );
                }
            });
        let log = cx.settings.log_scale;
        ui.small(if log {
            "log₁₀ mean |B_t| by position in the window (measured, episodes that ended; log scale set in cell 4)"
        } else {
            "Mean |B_t| by position in the window (measured, episodes that ended)"
        });
        by_position("compare_bias", "mean |B_t|", "log₁₀ mean |B_t|", log)
            .width(w)
            .height(180.0)
            .legend(Legend::default().position(Corner::LeftTop))
            .show(ui, |p| {
                for (i, a) in c.arms.iter().enumerate() {
                    let Some(b) = &a.live.bias else { continue };
                    let pts: Vec<[f64; 2]> = b
                        .mean_abs_by_position
                        .iter()
                        .enumerate()
                        .filter_map(|(t, v)| {
                            v.map(|v| [t as f64, if log { v.max(1e-12).log10() } else { v }])
                        })
                        .collect();
                    p.points(
                        Points::new(arm_label(a), PlotPoints::from(pts))
                            .color(colour(i))
                            .radius(2.5),
                    );
                    let cfg = &a.config.ppo;
                    if let crate::gae::PartialRule::Fixed(e) = cfg.partial
                        && e < cfg.horizon
                    {
                        p.vline(
                            VLine::new(
                                format!("ε = {e}: partial GAE trains left of it"),
                                e as f64 - 0.5,
                            )
                            .color(colour(i)),
                        );
                    }
                }
            });
        egui::CollapsingHeader::new("The same two runs at the command line")
            .id_salt("compare_commands")
            .show(ui, |ui| {
                for a in &c.arms {
                    ui.code(a.command());
                }
            });
        if stop {
            *cx.compare = None;
        } else if again {
            cx.requests.push(Request::TrainBoth);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::smoothed;

    #[test]
    fn the_curve_is_the_mean_of_the_last_20_episodes() {
        let pts: Vec<[f64; 2]> = (0..50).map(|i| [i as f64 * 10.0, i as f64]).collect();
        let s = smoothed(&pts);
        assert_eq!(s.len(), 50);
        assert_eq!(s[0], [0.0, 0.0]);
        // (0 + 1 + 2 + 3) / 4
        assert_eq!(s[3], [30.0, 1.5]);
        // The mean of 30..=49, computed naively.
        let naive: f64 = (30..50).map(|i| i as f64).sum::<f64>() / 20.0;
        assert!((s[49][1] - naive).abs() < 1e-12);
        assert_eq!(s[49][0], 490.0);
    }
}
