//! Cell 7 (desktop only): a sweep folder read back (`pgae::experiments`): the T × ε heat map
//! of final return, every configuration's learning curve and statistics, and its runs, each
//! of which can be opened in the notebook from its checkpoint.

use super::{Cell, CellCtx};
use crate::app::Request;
use crate::experiments::stats::{iqm, mean_ci};
use crate::experiments::{
    ByConfig, CHECKPOINT_FILE, CurveKind, Experiment, HeatMap, Run, RunState, config_label,
    final_returns, final_win_rates, finals_by_variant, mean_abs_biases, mean_curve,
};
use crate::palette::PALETTE;
use egui::{Color32, RichText};
use egui_plot::{Legend, Line, Plot, PlotPoints, Points, Polygon};
use std::path::{Path, PathBuf};

const TEXT: &str = "A sweep folder (`pgae sweep FILE --out DIR`, also one still running) read back as `pgae report` reads it. The heat map is mean final return (last 20 training episodes) over seeds by T and ε, the ε = T column framed in red as plain PPO (an ablation sweep of `[variant.*]` tables gets a chart by variant instead); click a cell (or a configuration below) to select it. The curves are each configuration's mean over seeds, the selected one with its 95 % band. \"Open\" continues a run from its checkpoint in this notebook, so the cells above show that run's policy, advantages and bias.";

/// Folders the cell offers without typing: sweep folders (with a `grid.json`) one level
/// under these.
const SEARCHED: [&str; 2] = ["results", "sweeps"];

#[derive(Default)]
pub struct ExperimentsCell {
    path: String,
    found: Option<Vec<PathBuf>>,
    exp: Option<Experiment>,
    error: Option<String>,
    env: usize,
    selected: Option<String>,
}

/// Viridis at `x` ∈ [0, 1] (matplotlib's at five stops, linear between them), the colour
/// map of `pgae report`'s heat map.
pub fn viridis(x: f64) -> Color32 {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let x = x.clamp(0.0, 1.0) as f32 * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f32;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    Color32::from_rgb(c(0), c(1), c(2))
}

fn find_sweeps() -> Vec<PathBuf> {
    let mut out = vec![];
    for root in SEARCHED {
        let Ok(rd) = std::fs::read_dir(root) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.join(crate::experiments::GRID_FILE).exists() {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

impl ExperimentsCell {
    /// The cell with the sweep in `dir` opened (the screenshot and the tests).
    pub fn opened(dir: &Path) -> Self {
        let mut c = Self::default();
        c.open(dir);
        c
    }

    fn open(&mut self, dir: &Path) {
        self.path = dir.display().to_string();
        // Read by its absolute path: what the folder is does not depend on later changes.
        let dir = &std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
        match Experiment::read(dir) {
            Ok(e) if e.runs.is_empty() => {
                self.error = Some(match e.unreadable.first() {
                    Some(u) => format!(
                        "{}: no readable run ({} unreadable, first: {u}; {} pending)",
                        dir.display(),
                        e.unreadable.len(),
                        e.missing.len()
                    ),
                    None => format!(
                        "{}: no run has a summary.json yet ({} pending); reload when the sweep has run a while",
                        dir.display(),
                        e.missing.len()
                    ),
                });
                self.exp = None;
            }
            Ok(e) => {
                if self.exp.as_ref().map(|x| &x.dir) != Some(&e.dir) {
                    self.env = 0;
                    self.selected = None;
                }
                self.exp = Some(e);
                self.error = None;
            }
            Err(e) => {
                self.error = Some(e);
                self.exp = None;
            }
        }
    }

    fn chooser(&mut self, ui: &mut egui::Ui) {
        let found = self.found.get_or_insert_with(find_sweeps).clone();
        ui.horizontal_wrapped(|ui| {
            ui.label("sweep folder");
            let edit = ui.add(
                egui::TextEdit::singleline(&mut self.path)
                    .hint_text("results/hopper-ablation")
                    .desired_width(320.0),
            );
            let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            let label = if self.exp.is_some() { "Reload" } else { "Open" };
            if (ui.button(label).clicked() || enter) && !self.path.trim().is_empty() {
                let p = PathBuf::from(self.path.trim());
                self.open(&p);
            }
        });
        if !found.is_empty() {
            // A closed combo box: the cell looks the same whatever folders exist.
            let mut pick: Option<PathBuf> = None;
            ui.horizontal_wrapped(|ui| {
                egui::ComboBox::from_id_salt("experiment_found")
                    .selected_text(format!("sweeps under {}/ …", SEARCHED.join("/, ")))
                    .width(320.0)
                    .show_ui(ui, |ui| {
                        for p in &found {
                            let current = self.exp.as_ref().is_some_and(|e| {
                                std::fs::canonicalize(p).is_ok_and(|p| e.dir == p)
                            });
                            if ui
                                .selectable_label(current, p.display().to_string())
                                .clicked()
                            {
                                pick = Some(p.clone());
                            }
                        }
                    });
            });
            if let Some(p) = pick {
                self.open(&p);
            }
        }
        if let Some(e) = &self.error {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
    }
}

impl Cell for ExperimentsCell {
    fn id(&self) -> &'static str {
        "experiments"
    }
    fn title(&self) -> &'static str {
        "8 · Experiments"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        self.chooser(ui);
        let Some(exp) = &self.exp else {
            if self.error.is_none() {
                ui.label("no sweep opened");
            }
            return;
        };
        let count = |s: RunState| exp.runs.iter().filter(|r| r.state == s).count();
        ui.label(format!(
            "{} runs read: {} done, {} running, {} interrupted, {} failed; {} without a summary yet{}",
            exp.runs.len(),
            count(RunState::Done),
            count(RunState::Running),
            count(RunState::Interrupted),
            count(RunState::Failed),
            exp.missing.len(),
            if exp.unreadable.is_empty() {
                String::new()
            } else {
                format!("; {} unreadable files ({})", exp.unreadable.len(), exp.unreadable[0])
            }
        ));
        let envs = exp.envs();
        self.env = self.env.min(envs.len().saturating_sub(1));
        if envs.len() > 1 {
            ui.horizontal_wrapped(|ui| {
                for (k, e) in envs.iter().enumerate() {
                    if ui.selectable_label(self.env == k, *e).clicked() && self.env != k {
                        self.env = k;
                        self.selected = None;
                    }
                }
            });
        }
        let Some(env) = envs.get(self.env).copied() else {
            return;
        };
        let by_cfg = exp.by_config(env);
        let runs: Vec<&Run> = by_cfg.values().flatten().copied().collect();
        let mut clicked: Option<String> = None;
        if let Some(map) = HeatMap::of(&runs) {
            heat_map(ui, &map, &runs, self.selected.as_deref(), &mut clicked);
        } else {
            variant_chart(ui, env, &runs);
        }
        configurations(ui, env, &by_cfg, self.selected.as_deref(), &mut clicked);
        if let Some(c) = clicked {
            self.selected = (self.selected.as_deref() != Some(&c)).then_some(c);
        }
        curves(ui, env, &by_cfg, self.selected.as_deref());
        if let Some(sel) = &self.selected
            && let Some(rs) = by_cfg.get(sel.as_str())
        {
            ui.strong(format!("runs of {sel}"));
            egui::Grid::new("experiment_runs")
                .striped(true)
                .show(ui, |ui| {
                    for h in ["seed", "state", "steps", "final return", "eval", ""] {
                        ui.small(h);
                    }
                    ui.end_row();
                    for r in rs {
                        ui.label(r.seed.to_string());
                        ui.label(r.state.label());
                        ui.label(r.summary.total_steps.to_string());
                        ui.label(fmt(r.final_return()));
                        ui.label(fmt(r.eval.as_ref().map(|e| e.mean_return)));
                        let has = r.path.join(CHECKPOINT_FILE).exists();
                        let b = ui.add_enabled(has, egui::Button::new("Open in the notebook"));
                        if b.clicked() {
                            cx.requests.push(Request::OpenRun(r.path.clone()));
                        }
                        if !has {
                            b.on_disabled_hover_text(format!(
                                "no {CHECKPOINT_FILE} in this run folder"
                            ));
                        }
                        ui.end_row();
                    }
                });
        }
    }
}

fn fmt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.1}")).unwrap_or_else(|| "–".into())
}

fn heat_map(
    ui: &mut egui::Ui,
    map: &HeatMap,
    runs: &[&Run],
    selected: Option<&str>,
    clicked: &mut Option<String>,
) {
    let (lo, hi) = map.range().unwrap_or((0.0, 1.0));
    let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    ui.small("final return by T and ε (mean over seeds; ε = T, framed, is plain PPO)");
    egui::Grid::new("experiment_heatmap")
        .spacing([3.0, 3.0])
        .show(ui, |ui| {
            ui.label("");
            for e in &map.partials {
                ui.strong(format!("ε = {e}"));
            }
            ui.end_row();
            for (i, t) in map.horizons.iter().enumerate() {
                ui.strong(format!("T = {t}"));
                for (j, e) in map.partials.iter().enumerate() {
                    let size = egui::vec2(96.0, 34.0);
                    match (map.cells.get(&(i, j)), map.config_of(runs, i, j)) {
                        (Some(&(v, n)), Some(cfg)) => {
                            let fill = viridis(norm(v));
                            let text = if norm(v) > 0.6 {
                                Color32::BLACK
                            } else {
                                Color32::WHITE
                            };
                            let mut b = egui::Button::new(
                                RichText::new(format!("{v:.0}  ({n})")).color(text),
                            )
                            .fill(fill)
                            .min_size(size);
                            if e == "T" {
                                b = b.stroke(egui::Stroke::new(2.5, Color32::RED));
                            }
                            if selected == Some(cfg) {
                                b = b.stroke(egui::Stroke::new(
                                    3.0,
                                    ui.visuals().selection.stroke.color,
                                ));
                            }
                            if ui
                                .add(b)
                                .on_hover_text(format!("{cfg}: {n} runs"))
                                .clicked()
                            {
                                *clicked = Some(cfg.to_string());
                            }
                        }
                        _ => {
                            ui.add_sized(size, egui::Label::new("–"));
                        }
                    }
                }
                ui.end_row();
            }
        });
}

fn configurations(
    ui: &mut egui::Ui,
    env: &str,
    by_cfg: &ByConfig,
    selected: Option<&str>,
    clicked: &mut Option<String>,
) {
    let games = by_cfg.values().flatten().any(|r| !r.win_curve.is_empty());
    egui::Grid::new("experiment_configs")
        .striped(true)
        .show(ui, |ui| {
            let mut heads = vec!["configuration", "seeds", "final return ± 95 % CI", "IQM"];
            if games {
                heads.push("win rate");
            }
            heads.push("mean |B_t|");
            for h in heads {
                ui.small(h);
            }
            ui.end_row();
            for (cfg, rs) in by_cfg {
                let label = config_label(cfg, env);
                if ui.selectable_label(selected == Some(cfg), label).clicked() {
                    *clicked = Some(cfg.to_string());
                }
                let finals = final_returns(rs);
                let (m, ci) = mean_ci(&finals);
                ui.label(rs.len().to_string());
                ui.label(if ci.is_finite() {
                    format!("{m:.1} ± {ci:.1}")
                } else {
                    format!("{m:.1}")
                });
                ui.label(format!("{:.1}", iqm(&finals)));
                if games {
                    let w = final_win_rates(rs);
                    ui.label(format!("{:.2}", mean_ci(&w).0));
                }
                let b = mean_abs_biases(rs);
                ui.label(if b.is_empty() {
                    "–".into()
                } else {
                    format!("{:.3e}", mean_ci(&b).0)
                });
                ui.end_row();
            }
        });
}

/// A sweep of `[variant.*]` tables (an ablation): final return by variant, each seed a dot and
/// the mean with its 95 % t-interval, where a T × ε map would average the variants into one
/// cell (as `pgae report`'s variants chart).
fn variant_chart(ui: &mut egui::Ui, env: &str, runs: &[&Run]) {
    let (names, per): (Vec<String>, Vec<Vec<f64>>) = finals_by_variant(runs).into_iter().unzip();
    if names.len() < 2 {
        return;
    }
    ui.small(format!(
        "{env}: final return by variant (mean of the last 20 training episodes; each dot a \
         seed, right of its bar: the mean's 95 % t-interval where a variant has ≥ 2 seeds)"
    ));
    for (n, v) in names.iter().zip(&per) {
        let (m, h) = mean_ci(v);
        ui.label(if v.is_empty() {
            format!("{n}: no finished run yet")
        } else if h.is_finite() {
            format!("{n}: {m:.1} ± {h:.1} ({} seeds)", v.len())
        } else {
            format!("{n}: {m:.1} (1 seed)")
        });
    }
    let labels = names.clone();
    Plot::new(("experiment_variants", env))
        .height(240.0)
        .allow_scroll(false)
        .x_axis_label("variant")
        .y_axis_label("final return")
        .x_axis_formatter(move |mark, _| {
            let i = mark.value.round();
            if (mark.value - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .include_x(-0.5)
        .include_x(names.len() as f64 - 0.5)
        .show(ui, |p| {
            for (k, (n, v)) in names.iter().zip(&per).enumerate() {
                let [r, g, b] = PALETTE[k % PALETTE.len()];
                let color = Color32::from_rgb(r, g, b);
                let x = k as f64;
                // The seeds just right of the bar, so neither hides the other.
                let dots: Vec<[f64; 2]> = v.iter().map(|f| [x + 0.25, *f]).collect();
                p.points(
                    Points::new(format!("{n} seeds"), PlotPoints::from(dots))
                        .radius(3.0)
                        .color(color.gamma_multiply(0.6)),
                );
                if v.len() >= 2 {
                    let (m, h) = mean_ci(v);
                    p.line(
                        Line::new(
                            format!("{n} 95 % CI"),
                            PlotPoints::from(vec![[x, m - h], [x, m + h]]),
                        )
                        .color(color)
                        .width(3.0),
                    );
                    p.line(
                        Line::new(
                            format!("{n} mean"),
                            PlotPoints::from(vec![[x - 0.12, m], [x + 0.12, m]]),
                        )
                        .color(color)
                        .width(3.0),
                    );
                }
            }
        });
}

fn curves(ui: &mut egui::Ui, env: &str, by_cfg: &ByConfig, selected: Option<&str>) {
    ui.small(format!(
        "{env}: mean return of the last 20 episodes against env steps (mean over seeds)"
    ));
    Plot::new(("experiment_curves", env))
        .height(260.0)
        .allow_scroll(false)
        .legend(Legend::default())
        .x_axis_label("env steps")
        .show(ui, |p| {
            for (k, (cfg, rs)) in by_cfg.iter().enumerate() {
                let pts = mean_curve(rs, 60, CurveKind::Return);
                let label = config_label(cfg, env);
                let [r, g, b] = PALETTE[k % PALETTE.len()];
                let color = Color32::from_rgb(r, g, b);
                let chosen = selected == Some(*cfg);
                if chosen {
                    let band: Vec<[f64; 2]> = pts
                        .iter()
                        .map(|q| [q.0, q.1 + q.2])
                        .chain(pts.iter().rev().map(|q| [q.0, q.1 - q.2]))
                        .collect();
                    p.polygon(
                        Polygon::new(format!("{label} 95 % band"), PlotPoints::from(band))
                            .fill_color(color.gamma_multiply(0.2))
                            .stroke(egui::Stroke::NONE),
                    );
                }
                let line: Vec<[f64; 2]> = pts.iter().map(|q| [q.0, q.1]).collect();
                p.line(
                    Line::new(label, PlotPoints::from(line))
                        .color(color)
                        .width(if chosen { 3.0 } else { 1.5 }),
                );
            }
        });
}

#[cfg(test)]
mod tests {
    use super::viridis;

    #[test]
    fn viridis_ends_and_middle_are_matplotlibs() {
        // matplotlib's viridis: 0 → #440154, 0.5 → #21918c, 1 → #fde725.
        assert_eq!(viridis(0.0), egui::Color32::from_rgb(0x44, 0x01, 0x54));
        assert_eq!(viridis(0.5), egui::Color32::from_rgb(0x21, 0x91, 0x8c));
        assert_eq!(viridis(1.0), egui::Color32::from_rgb(0xfd, 0xe7, 0x25));
        assert_eq!(viridis(7.0), viridis(1.0));
    }
}
