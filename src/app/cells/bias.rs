//! Cell 4: mean B_t by position in the window, with the theory (γλ)^{T−t}·B_T.

use super::{Cell, CellCtx};
use crate::app::plot_style as style;
use egui_plot::{Legend, Line, PlotPoints, Points};

pub struct BiasCell;

const TEXT: &str = r"For every step whose episode has ended, $B_t = \hat{A}_t^D - \hat{A}_t^T$. The plot shows the mean $|B_t|$ by its position $t$ in the window over the recent rollouts (the last 10; with fewer than 4 envs enough for 32 samples per position: 32 rollouts with one env), over samples whose episode went on past their window (blue dots). Eq. 19 of the paper says the bias decays geometrically away from the window's end:

$$B_t = (\gamma\lambda)^{T-t} \cdot B_T$$

The theory curve (vermillion) $(\gamma\lambda)^{a-t} \cdot |B_a|$ is anchored at the last position $a$ with at least 16 samples; past $a$ it is extrapolated (with $\varepsilon < T$, positions from ε on are not trained on, so they are rarely measured), and the linear plot draws it only up to 1.5 × the largest measured value (the log plot all of it). The fitted decay rate is compared with γλ.

The plot below it is $\mathrm{Var}(\hat{A}_t)$ of the used advantages by position (Eq. 24 of the paper: the variance grows with $T - t$, the cost that a larger window pays for its smaller bias). The Rerun viewer shows the same numbers.

With ε = auto (orange) the trainer chooses the next ε after every update: with $\hat{e}_t$ the estimated $|B_t|$ (measured where a position has at least 16 samples, else $\rho^{q-t} \cdot |B_q|$ from the nearest measured position $q$, ρ the fitted decay or γλ) and $h = \tau \cdot \mathrm{std}(\hat{A})$ the threshold, ε = the number of leading positions whose running maximum of $\hat{e}$ stays at most $h$, clamped to $[T/8, T]$ and to $[\varepsilon/2, 2\varepsilon]$ of the current one; ε = T until enough episodes have ended.";

impl Cell for BiasCell {
    fn id(&self) -> &'static str {
        "bias"
    }
    fn title(&self) -> &'static str {
        "4 · Bias by position in the window"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        ui.checkbox(&mut cx.settings.log_scale, "log scale (log₁₀ |B_t|)");
        let Some(b) = &cx.live.bias else {
            ui.label("waiting for episodes to end (B_t needs the complete episode)…");
            return;
        };
        let log = cx.settings.log_scale;
        let tf = |v: f64| {
            if log { v.abs().max(1e-12).log10() } else { v }
        };
        let series = |v: &[Option<f64>], abs: bool| -> Vec<[f64; 2]> {
            v.iter()
                .enumerate()
                .filter_map(|(t, x)| x.map(|x| [t as f64, tf(if abs { x.abs() } else { x })]))
                .collect()
        };
        let measured = series(&b.mean_abs_by_position, true);
        let theory = if log {
            series(&b.theory_by_position, true)
        } else {
            series(&b.theory_within_measured(), true)
        };
        let auto = cx.live.bias_report.as_ref().and_then(|r| r.auto.clone());
        if let Some(a) = &auto {
            ui.label(format!(
                "auto: ε = {} for the next window · threshold τ·std(Â) = {:.4}{}",
                a.partial,
                a.threshold,
                if a.ready {
                    ""
                } else {
                    " (waiting for episodes: ε = T)"
                }
            ));
        }
        ui.label(format!(
            "{} samples · mean |B_t| = {:.4} · mean B_t = {:.4} · fitted decay {} vs γλ = {:.4}",
            b.count,
            b.mean_abs_bias,
            b.mean_bias,
            b.fitted_decay
                .map(|d| format!("{d:.4}"))
                .unwrap_or_else(|| "–".into()),
            b.gamma_lambda
        ));
        if let Some(m) = &cx.live.last_metrics {
            let total = (m.used_samples + m.carried_samples).max(1);
            ui.label(format!(
                "share of samples used by the last update: {:.0}%",
                100.0 * m.used_samples as f64 / total as f64
            ));
        }
        // The whole window on the x axis from the first sample on (one measured position alone
        // made a plot of 15.0–15.9), and the legend above the lower end of the data.
        let last = cx.settings.horizon.saturating_sub(1) as f64;
        let corner = style::quiet_top_corner(&measured);
        style::by_position("bias_plot", "mean |B_t|", "log₁₀ mean |B_t|", log)
            .height(220.0)
            .include_x(0.0)
            .include_x(last)
            .legend(Legend::default().position(corner))
            .show(ui, |p| {
                p.points(
                    Points::new(
                        if log {
                            "mean |B_t| (log₁₀)"
                        } else {
                            "mean |B_t|"
                        },
                        PlotPoints::from(measured),
                    )
                    .color(style::BLUE)
                    .radius(2.5),
                );
                let anchor = b
                    .theory_anchor
                    .map(|a| format!("Eq. 19: (γλ)^(a−t)·|B_a|, a = {a}"))
                    .unwrap_or_else(|| "Eq. 19".into());
                p.line(
                    Line::new(anchor, PlotPoints::from(theory))
                        .color(style::VERMILLION)
                        .width(2.0),
                );
                if let Some(m) = &cx.live.last_metrics {
                    p.vline(
                        egui_plot::VLine::new(
                            format!("ε = {}: trained on positions left of it", m.partial),
                            m.partial as f64 - 0.5,
                        )
                        .color(style::PURPLE),
                    );
                }
                if let Some(a) = auto.as_ref().filter(|a| a.ready) {
                    let est: Vec<[f64; 2]> = a
                        .estimate
                        .iter()
                        .enumerate()
                        .map(|(t, v)| [t as f64, if log { tf(*v) } else { *v }])
                        .collect();
                    p.line(
                        Line::new("auto: estimated |B_t|", PlotPoints::from(est))
                            .color(style::ORANGE),
                    );
                    p.hline(
                        egui_plot::HLine::new("auto: threshold τ·std(Â)", tf(a.threshold))
                            .color(style::ORANGE),
                    );
                    p.vline(
                        egui_plot::VLine::new("auto: chosen ε", a.partial as f64)
                            .color(style::ORANGE),
                    );
                }
            });
        // Eq. 24: the variance of the used advantages by position, the other half of the
        // trade-off (it grows with T − t).
        let var = series(&b.advantage_var_by_position, true);
        if var.is_empty() {
            ui.label("Var(Â_t) by position: not measured yet (needs 2 used steps per position)");
            return;
        }
        ui.label(if log {
            "Var(Â_t) of the used advantages by position (log₁₀; Eq. 24 predicts it grows with T − t)"
        } else {
            "Var(Â_t) of the used advantages by position (Eq. 24 predicts it grows with T − t)"
        });
        let corner = style::quiet_top_corner(&var);
        style::by_position("variance_plot", "Var(Â_t)", "log₁₀ Var(Â_t)", log)
            .height(140.0)
            .include_x(0.0)
            .include_x(last)
            .legend(Legend::default().position(corner))
            .show(ui, |p| {
                p.points(
                    Points::new("Var(Â_t)", PlotPoints::from(var))
                        .color(style::SKY)
                        .radius(2.5),
                );
                if let Some(m) = &cx.live.last_metrics {
                    p.vline(
                        egui_plot::VLine::new(format!("ε = {}", m.partial), m.partial as f64 - 0.5)
                            .color(style::PURPLE),
                    );
                }
            });
    }
}
