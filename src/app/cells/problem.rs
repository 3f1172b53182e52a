//! Cell 1: the problem, with a small synthetic trajectory whose advantages follow the sliders.

use super::{Cell, CellCtx};
use crate::app::plot_style::{self as style, hover};
use crate::gae::{self, Bootstrap, GaeParams, Steps};
use egui_plot::{Legend, Line, Plot, PlotPoints, Points, VLine};

pub struct ProblemCell {
    gamma: f32,
    gae_lambda: f32,
    horizon: usize,
    partial: usize,
    /// What the window's last step bootstraps with: the critic's value or 0 (the paper's Eq. 12).
    bootstrap: Bootstrap,
    steps: SyntheticTrajectory,
}

/// 64 steps of a made-up task: small noisy rewards, a value function that lags behind, and
/// an episode that terminates at step 49 with a +5 reward (then a new one starts).
struct SyntheticTrajectory {
    reward: Vec<f32>,
    value: Vec<f32>,
    next_value: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl SyntheticTrajectory {
    fn new() -> Self {
        let n = 64;
        let end = 49;
        let reward: Vec<f32> = (0..n)
            .map(|t| {
                if t == end {
                    5.0
                } else {
                    0.1 + 0.05 * ((t as f32) * 1.7).sin()
                }
            })
            .collect();
        let value: Vec<f32> = (0..n)
            .map(|t| {
                let d = if t <= end { end - t } else { n - t } as f32;
                1.5 + 0.5 * (-d / 15.0).exp() + 0.2 * ((t as f32) * 0.4).cos()
            })
            .collect();
        let next_value = (0..n)
            .map(|t| if t + 1 < n { value[t + 1] } else { value[t] })
            .collect();
        let terminated = (0..n).map(|t| t == end).collect();
        Self {
            reward,
            value,
            next_value,
            terminated,
            truncated: vec![false; n],
        }
    }
}

impl Default for ProblemCell {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            gae_lambda: 0.95,
            horizon: 16,
            partial: 8,
            bootstrap: Bootstrap::Value,
            steps: SyntheticTrajectory::new(),
        }
    }
}

const TEXT: &str = r#"PPO collects rollouts of **T** steps. The GAE at step $t$ can only look $T - t$ steps ahead:

$$\hat{A}_t^T = \sum_{l=0}^{T-t} (\gamma\lambda)^l \, \delta_{t+l}, \quad \delta_t = r_t + \gamma V(s_{t+1}) - V(s_t)$$

The GAE of the complete episode (D for the whole episode) sees every step until it ends. The gap between the two (Eq. 19)

$$B_t = \hat{A}_t^D - \hat{A}_t^T = (\gamma\lambda)^{T-t} \cdot B_T$$

is largest at the end of the rollout. **Partial GAE** computes all T advantages but trains only on the first **ε** of them and keeps the other T − ε samples as the start of the next rollout (if the episode ended inside the rollout, every step up to its end is used). ε = T is plain PPO.

Drag the sliders: the plot shows this made-up 64-step trajectory cut into windows of T steps.

**Bootstrap** is what the window's last step looks ahead with. With *the critic's value* (CleanRL, Stable-Baselines3) $\delta_T = r_T + \gamma V(s_{T+1}) - V(s_T)$, so $B_T$ is only the critic's error, as large as the critic is wrong (this made-up critic is quite wrong). With *zero* (the paper's Eq. 12 and its authors' code) $\delta_T = r_T - V(s_T)$: $B_T$ holds the whole missing return $\gamma V(s_{T+1})$ on top, and the tail of every window is far more biased. Switch it and watch $B_t$ near each window's end: that tail is what ε trims. pgae's declared studies measured partial GAE under both (docs/results.md, "Should I use partial GAE?")."#;

impl Cell for ProblemCell {
    fn id(&self) -> &'static str {
        "problem"
    }
    fn title(&self) -> &'static str {
        "1 · The problem: truncated rollouts bias the advantage"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        if let Some(p) = cx.lesson.problem.take() {
            (self.gamma, self.gae_lambda) = (p.gamma, p.gae_lambda);
            (self.horizon, self.partial, self.bootstrap) = (p.horizon, p.partial, p.bootstrap);
        }
        super::controls_row(ui, |ui| {
            ui.add(egui::Slider::new(&mut self.gamma, 0.0..=1.0).text("γ"));
            ui.add(egui::Slider::new(&mut self.gae_lambda, 0.0..=1.0).text("λ"));
            ui.add(egui::Slider::new(&mut self.horizon, 1..=64).text("T"));
            self.partial = self.partial.min(self.horizon);
            ui.add(egui::Slider::new(&mut self.partial, 1..=self.horizon).text("ε"));
        });
        ui.horizontal_wrapped(|ui| {
            ui.label("bootstrap:");
            ui.radio_value(&mut self.bootstrap, Bootstrap::Value, "the critic's value");
            ui.radio_value(
                &mut self.bootstrap,
                Bootstrap::Zero,
                "zero (the paper's Eq. 12)",
            );
        });
        let params = GaeParams {
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            bootstrap: self.bootstrap,
        };
        let s = &self.steps;
        let steps = Steps {
            reward: &s.reward,
            value: &s.value,
            next_value: &s.next_value,
            terminated: &s.terminated,
            truncated: &s.truncated,
        };
        let report = match gae::analyze(&params, &steps, self.horizon, self.partial) {
            Ok(r) => r,
            Err(e) => {
                ui.colored_label(ui.visuals().error_fg_color, e.to_string());
                return;
            }
        };
        let pick = |f: &dyn Fn(&gae::StepReport) -> Option<f32>| -> Vec<[f64; 2]> {
            report
                .iter()
                .filter_map(|r| f(r).map(|y| [r.t as f64, y as f64]))
                .collect()
        };
        let trunc = pick(&|r| r.truncated_advantage);
        let full = pick(&|r| r.full_advantage);
        let bias = pick(&|r| r.bias);
        let unused: Vec<[f64; 2]> = report
            .iter()
            .filter(|r| !r.used)
            .map(|r| [r.t as f64, 0.0])
            .collect();
        let mean_abs = if bias.is_empty() {
            0.0
        } else {
            bias.iter().map(|p| p[1].abs()).sum::<f64>() / bias.len() as f64
        };
        ui.label(format!(
            "used steps: {} of {} · mean |B_t| over used steps: {mean_abs:.4}",
            bias.len(),
            report.len()
        ));
        // Room above the data for the legend (five entries), so that it never covers a curve.
        let (lo, hi) = full
            .iter()
            .chain(&trunc)
            .chain(&bias)
            .fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
        Plot::new("problem_plot")
            .height(260.0)
            .legend(Legend::default().position(egui_plot::Corner::RightTop))
            .include_y(hi + 0.9 * (hi - lo).max(0.5))
            .include_y(lo)
            .x_axis_label("step t of the made-up trajectory")
            .y_axis_label("advantage")
            .label_formatter(hover("step t", "value"))
            .allow_scroll(false)
            .show(ui, |p| {
                p.line(
                    Line::new("full-episode GAE Â^D", PlotPoints::from(full))
                        .color(style::VERMILLION)
                        .width(2.0),
                );
                p.points(
                    Points::new("used truncated GAE Â^T", PlotPoints::from(trunc))
                        .color(style::BLUE)
                        .radius(2.5),
                );
                p.line(
                    Line::new("B_t = Â^D − Â^T", PlotPoints::from(bias))
                        .color(style::GREEN)
                        .width(2.0),
                );
                p.points(
                    Points::new("never used", PlotPoints::from(unused))
                        .color(style::PURPLE)
                        .radius(1.5),
                );
                p.vline(VLine::new("episode end", 49.0).color(style::PURPLE));
            });
    }
}
