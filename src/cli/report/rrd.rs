//! `report.rrd`: a sweep's learning curves as a Rerun recording, to browse beside a run's own
//! recording. Per configuration the mean over seeds and its 95 % band
//! (`/curves/<env>/<configuration>/{mean,ci95_lower,ci95_upper}`), and every run's own curve
//! (`/runs/<env>/<configuration>/seed<k>`), on the `env_step` timeline.

use pgae::experiments::{ByConfig, CurveKind, config_label, mean_curve};
use pgae::palette::PALETTE;
use pgae::telemetry::blueprint::{self, Layout, Node, Span, View, ViewKind};
use pgae::telemetry::memory::MemoryRecording;
use pgae::telemetry::recorder::Recorder;
use re_sdk_types::archetypes as ar;

const APP_ID: &str = "pgae-report";

pub(super) struct ReportRecording {
    rec: MemoryRecording,
    /// Environments and their configurations' short names, in order.
    envs: Vec<(String, Vec<String>)>,
}

impl ReportRecording {
    pub(super) fn new(name: &str) -> Self {
        ReportRecording {
            rec: MemoryRecording::new(APP_ID, name),
            envs: Vec::new(),
        }
    }

    /// The viewer layout: per environment, the configurations' means with their bands beside
    /// every run's curve, each over the whole run (not Rerun's default window at the cursor).
    pub(super) fn layout(&self) -> Layout {
        let view = |name: String, contents: Vec<String>| {
            Node::View(View {
                kind: ViewKind::TimeSeries,
                name,
                origin: "/".into(),
                contents,
                spans: vec![("env_step", Span::WholeRun)],
            })
        };
        // The means alone first: with few seeds the t-interval is wide enough to squash them.
        let rows: Vec<Node> = self
            .envs
            .iter()
            .map(|(env, cfgs)| {
                Node::Horizontal(
                    vec![
                        Node::Tabs(vec![
                            view(
                                format!("{env}: return, mean over seeds"),
                                cfgs.iter()
                                    .map(|c| format!("/curves/{env}/{c}/mean"))
                                    .collect(),
                            ),
                            view(
                                format!("{env}: mean and 95 % band"),
                                vec![format!("/curves/{env}/**")],
                            ),
                        ]),
                        view(
                            format!("{env}: return of every run"),
                            vec![format!("/runs/{env}/**")],
                        ),
                    ],
                    vec![0.6, 0.4],
                )
            })
            .collect();
        let shares = vec![1.0; rows.len()];
        Layout {
            root: if rows.len() == 1 {
                rows.into_iter().next().expect("one row")
            } else {
                Node::Vertical(rows, shares)
            },
            timeline: "env_step",
            collapse_side_panels: true,
        }
    }

    pub(super) fn add_env(&mut self, env: &str, by_cfg: &ByConfig, points: usize) {
        let shorts: Vec<String> = by_cfg
            .keys()
            .map(|c| config_label(c, env).to_string())
            .collect();
        self.envs.push((env.to_string(), shorts));
        for (k, (cfg, rs)) in by_cfg.iter().enumerate() {
            let short = config_label(cfg, env);
            let color = PALETTE[k % PALETTE.len()];
            let faint = color.map(|c| ((c as u16 + 2 * 255) / 3) as u8);
            let base = format!("/curves/{env}/{short}");
            let rec = &mut self.rec;
            rec.log_static(
                &format!("{base}/mean"),
                &ar::SeriesLines::new()
                    .with_names([format!("{short} (mean of {} seeds)", rs.len())])
                    .with_colors([color])
                    .with_widths([2.0]),
            );
            for side in ["ci95_lower", "ci95_upper"] {
                rec.log_static(
                    &format!("{base}/{side}"),
                    &ar::SeriesLines::new()
                        .with_names([format!("{short} 95 % band")])
                        .with_colors([faint]),
                );
            }
            for (x, m, ci) in mean_curve(rs, points, CurveKind::Return) {
                rec.set_time_sequence("env_step", x.round() as i64);
                rec.log(&format!("{base}/mean"), &ar::Scalars::single(m));
                rec.log(&format!("{base}/ci95_lower"), &ar::Scalars::single(m - ci));
                rec.log(&format!("{base}/ci95_upper"), &ar::Scalars::single(m + ci));
            }
            for r in rs {
                let path = format!("/runs/{env}/{short}/seed{}", r.seed);
                rec.reset_time();
                rec.log_static(
                    &path,
                    &ar::SeriesLines::new()
                        .with_names([format!("{short} seed {}", r.seed)])
                        .with_colors([color]),
                );
                for (x, y) in &r.curve {
                    if y.is_finite() {
                        rec.set_time_sequence("env_step", x.round() as i64);
                        rec.log(&path, &ar::Scalars::single(*y));
                    }
                }
            }
            rec.reset_time();
        }
    }

    pub(super) fn finish(mut self) -> Result<Vec<u8>, String> {
        let (mut msgs, activation) = blueprint::to_messages(&self.layout(), APP_ID);
        msgs.push(activation.into());
        self.rec.attach(msgs);
        self.rec.to_rrd_bytes()
    }
}
