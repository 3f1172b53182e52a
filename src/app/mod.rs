//! The notebook app (`pgae app`): an eframe window with a column of cells (see [`cells`]),
//! a trainer running beside it ([`runner`]), and what it reported folded into [`live`].
//!
//! The UI thread never waits on the trainer: commands and events go through bounded queues,
//! plots keep bounded histories. The same code runs in the browser (`web/`), where the
//! trainer is stepped inside the frame loop with a time budget per frame.

pub mod cells;
pub mod compare;
pub mod fonts;
pub mod lesson;
pub mod live;
pub mod math;
#[cfg(not(target_arch = "wasm32"))]
mod native;
pub mod plot_style;
pub mod runner;
pub mod settings;
mod status;
#[cfg(target_arch = "wasm32")]
mod web;
#[cfg(not(target_arch = "wasm32"))]
use native::Screenshot;
#[cfg(not(target_arch = "wasm32"))]
pub use native::run_native;
pub use status::FrameStats;

use cells::{Cell, CellCtx};
use live::LiveState;
use runner::Runner;
use settings::Settings;
use web_time::Instant;

/// What a cell asks the app to do (outside its own widgets).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// Start a new run with the current settings.
    Restart,
    /// Stream the run to a Rerun viewer (spawned if none is listening).
    OpenRerun,
    /// Start or stop recording the run into an .rrd file.
    ToggleRecord,
    /// Save the recording kept in the page as an .rrd file (the browser build).
    DownloadRrd,
    /// Continue the run in this folder from its `checkpoint.pgae` (the Experiments cell).
    OpenRun(std::path::PathBuf),
    /// Train plain PPO and partial GAE side by side with the current settings (the compare
    /// cell; `window.pgae.train_both()` in the page), pausing the notebook's own run.
    TrainBoth,
}

/// The browser build records every run in memory for "Download .rrd" up to this many bytes
/// of Rerun chunks, then stops recording (and says so) rather than exhaust the tab's memory.
#[cfg(all(feature = "rrd", target_arch = "wasm32"))]
const PAGE_RECORDING_CAP: u64 = 128 << 20;

pub struct PgaeApp {
    pub settings: Settings,
    pub runner: Runner,
    pub live: LiveState,
    cells: Vec<Box<dyn Cell>>,
    md: egui_commonmark::CommonMarkCache,
    pub frames: FrameStats,
    /// Whether the status line shows the UI's frame time and rate (off in the layout snapshot:
    /// the one figure that differs from frame to frame).
    pub show_frame_timing: bool,
    /// Messages for the status line (Rerun, recording).
    pub notice: Option<String>,
    #[cfg(not(target_arch = "wasm32"))]
    screenshot: Option<Screenshot>,
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    viewer: Option<crate::telemetry::rerun_sink::RerunLogger>,
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    recorder: Option<(
        crate::telemetry::rerun_sink::RerunLogger,
        std::path::PathBuf,
    )>,
    /// The run recorded in the page (the browser build's "Download .rrd"); `None` once the
    /// cap was reached.
    #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
    page_recording: Option<crate::telemetry::rerun_sink::RerunLogger>,
    /// Per-frame training budget in the browser.
    pub frame_budget: std::time::Duration,
    /// Whether [`fonts::definitions`] was handed to egui yet.
    fonts_set: bool,
    /// What the lesson's current step asks of the cells.
    lesson: lesson::LessonRequests,
    /// Plain PPO and partial GAE training side by side (the compare cell), if started.
    pub compare: Option<compare::Comparison>,
}

#[cfg(not(target_arch = "wasm32"))]
const SETTINGS_KEY: &str = "pgae-settings";

impl PgaeApp {
    /// The app with `settings`, training at once.
    pub fn new(settings: Settings) -> Self {
        let runner = Runner::start(settings.run_config());
        Self {
            runner,
            live: LiveState::new(),
            cells: cells::all(),
            md: Default::default(),
            frames: FrameStats::default(),
            show_frame_timing: true,
            notice: None,
            #[cfg(not(target_arch = "wasm32"))]
            screenshot: Screenshot::from_env(),
            #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
            viewer: None,
            #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
            recorder: None,
            #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
            page_recording: Some(Self::page_recording(&settings.env_id)),
            settings,
            frame_budget: std::time::Duration::from_millis(8),
            fonts_set: false,
            lesson: Default::default(),
            compare: None,
        }
    }

    /// Opens the sweep folder `dir` in the Experiments cell (`pgae app --sweep DIR`).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn open_experiment(&mut self, dir: &std::path::Path) {
        for c in self.cells.iter_mut() {
            if c.id() == "experiments" {
                *c = Box::new(cells::ExperimentsCell::opened(dir));
            }
        }
    }

    /// The app with its trainer paused before the first rollout (for pictures and tests).
    pub fn new_paused(settings: Settings) -> Self {
        let app = Self::new(settings);
        app.runner.send(crate::events::Command::Pause);
        app
    }

    /// Restores the last settings from eframe's storage (or the URL hash on the web).
    pub fn from_creation_context(cc: &eframe::CreationContext<'_>, hash: Option<&str>) -> Self {
        #[cfg(not(target_arch = "wasm32"))]
        let stored: Option<Settings> = cc.storage.and_then(|s| eframe::get_value(s, SETTINGS_KEY));
        // In the page the URL hash is the only store (eframe's persistence is not built there).
        #[cfg(target_arch = "wasm32")]
        let stored: Option<Settings> = {
            let _ = cc;
            None
        };
        let settings = hash
            .and_then(Settings::from_hash)
            .or(stored)
            .filter(|s| crate::env::is_choice(&s.env_id))
            .unwrap_or_default();
        Self::new(settings)
    }

    #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
    fn page_recording(env_id: &str) -> crate::telemetry::rerun_sink::RerunLogger {
        use crate::telemetry::rerun_sink::{LogOptions, RerunLogger};
        RerunLogger::in_memory(env_id, LogOptions::default())
    }

    /// The Rerun layout's per-step window fits the current T and number of envs.
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    fn log_options(&self) -> crate::telemetry::rerun_sink::LogOptions {
        let run = self.settings.run_config();
        crate::telemetry::rerun_sink::LogOptions::for_run(run.ppo.num_envs, run.ppo.horizon)
    }

    fn restart(&mut self) {
        self.runner.restart(self.settings.run_config());
        self.live = LiveState::new();
        // A new run, a new recording (download the old one first to keep it).
        #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
        {
            self.page_recording = Some(Self::page_recording(&self.settings.env_id));
        }
    }

    #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
    fn download_rrd(&mut self) {
        let Some(rec) = &mut self.page_recording else {
            self.notice = Some(format!(
                "the recording stopped at its {} MiB cap; restart to record a new run",
                PAGE_RECORDING_CAP >> 20
            ));
            return;
        };
        let name = format!("pgae-{}.rrd", self.settings.env_id);
        self.notice = Some(match rec.to_rrd_bytes() {
            Ok(bytes) => match web::download(&bytes, &name, "application/octet-stream") {
                Ok(()) => format!(
                    "{name}: {} KiB; open it with the Rerun viewer 0.36: `rerun {name}`",
                    bytes.len() / 1024
                ),
                Err(e) => format!("download failed: {e}"),
            },
            Err(e) => e,
        });
    }

    /// Continues the run saved in `dir` in the notebook: the trainer from its checkpoint,
    /// the controls set to its configuration.
    #[cfg(not(target_arch = "wasm32"))]
    fn open_run(&mut self, dir: &std::path::Path) {
        let path = dir.join(crate::experiments::CHECKPOINT_FILE);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) => {
                self.notice = Some(format!(
                    "cannot open {}: {e} (a finished run keeps its checkpoint; run the sweep to make one)",
                    path.display()
                ));
                return;
            }
        };
        match self.runner.open_checkpoint(bytes) {
            Ok(run) => {
                let run = run.clone();
                self.settings.follow_run(&run);
                self.live = LiveState::new();
                self.notice = Some(format!(
                    "opened {} ({}, T = {}, ε = {}): training goes on from its checkpoint; Restart starts a new run",
                    dir.display(),
                    run.env_id,
                    run.ppo.horizon,
                    run.ppo.partial
                ));
            }
            Err(e) => self.notice = Some(format!("cannot open {}: {e}", path.display())),
        }
    }

    fn handle(&mut self, r: Request) {
        match r {
            Request::Restart => self.restart(),
            Request::TrainBoth => {
                self.compare = Some(compare::Comparison::start(&self.settings));
                self.runner.send(crate::events::Command::Pause);
            }
            #[cfg(not(target_arch = "wasm32"))]
            Request::OpenRun(dir) => self.open_run(&dir),
            #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
            Request::OpenRerun => {
                use crate::telemetry::rerun_sink::{RerunLogger, RerunTarget};
                match RerunLogger::new(
                    &RerunTarget::Spawn,
                    &self.settings.env_id,
                    self.log_options(),
                ) {
                    Ok(l) => {
                        self.viewer = Some(l);
                        self.notice = Some("streaming to the Rerun viewer".into());
                    }
                    Err(e) => self.notice = Some(e),
                }
            }
            #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
            Request::ToggleRecord => {
                use crate::telemetry::rerun_sink::{RerunLogger, RerunTarget};
                if let Some((mut l, path)) = self.recorder.take() {
                    l.flush();
                    self.notice = Some(format!("recording saved to {}", path.display()));
                } else {
                    let secs = web_time::SystemTime::now()
                        .duration_since(web_time::UNIX_EPOCH)
                        .map(|d| d.as_secs())
                        .unwrap_or(0);
                    let path = std::path::PathBuf::from("runs")
                        .join(format!("app-{}-{secs}.rrd", self.settings.env_id));
                    let _ = std::fs::create_dir_all("runs");
                    match RerunLogger::new(
                        &RerunTarget::Save(path.clone()),
                        &self.settings.env_id,
                        self.log_options(),
                    ) {
                        Ok(l) => {
                            self.notice = Some(format!("recording to {}", path.display()));
                            self.recorder = Some((l, path));
                        }
                        Err(e) => self.notice = Some(e),
                    }
                }
            }
            #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
            Request::DownloadRrd => self.download_rrd(),
            #[allow(unreachable_patterns)]
            _ => {
                self.notice =
                    Some("Rerun streaming needs the desktop build with the `rerun` feature".into())
            }
        }
    }

    /// Takes the trainer's events (and feeds the Rerun sinks).
    pub fn poll(&mut self) {
        // In the browser training shares the frame: two thirds of the frame interval (training
        // then gets twice the drawing's time, so a slow, software-rendered page still trains;
        // at 60 fps that is 11 of the 16.7 ms), at least 8 ms, at most 40 ms. (Half the
        // interval trained CartPole at 1 476 steps/s in the web test; see the README.)
        #[cfg(target_arch = "wasm32")]
        {
            let fps = self.frames.fps();
            let interval_ms = if fps > 0.0 { 1000.0 / fps } else { 16.0 };
            self.frame_budget = std::time::Duration::from_secs_f64(
                (2.0 / 3.0 * interval_ms).clamp(8.0, 40.0) / 1000.0,
            );
        }
        self.runner.frame_step(self.frame_budget);
        // The side-by-side pair: in the page each of the two gets half the frame's budget (the
        // notebook's own run is paused meanwhile); natively they train on their threads.
        if let Some(c) = &mut self.compare {
            c.poll(self.frame_budget / 2);
        }
        let events = self.runner.poll();
        #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
        for e in &events {
            if let Some(v) = &mut self.viewer {
                v.log(e);
            }
            if let Some((r, _)) = &mut self.recorder {
                r.log(e);
            }
        }
        #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
        {
            if let Some(rec) = &mut self.page_recording {
                for e in &events {
                    rec.log(e);
                }
                if rec
                    .memory()
                    .is_some_and(|m| m.approx_bytes() > PAGE_RECORDING_CAP)
                {
                    self.page_recording = None;
                    self.notice = Some(format!(
                        "the in-page recording reached {} MiB and stopped; restart to record again",
                        PAGE_RECORDING_CAP >> 20
                    ));
                }
            }
            // `window.pgae.download_rrd()` from the page's JavaScript (and the web test).
            if web::take_download_request() {
                self.download_rrd();
            }
            // `window.pgae.train_both()`: what the compare cell's button does.
            if web::take_train_both_request() {
                self.handle(Request::TrainBoth);
            }
        }
        #[cfg(target_arch = "wasm32")]
        for e in &events {
            if let crate::events::Event::Checkpoint { bytes: Some(b), .. } = e {
                let name = format!("pgae-{}.pgae", self.settings.env_id);
                if let Err(err) = web::download(b, &name, "application/octet-stream") {
                    self.notice = Some(format!("download failed: {err}"));
                }
            }
        }
        self.live.apply(events);
    }

    /// The whole notebook (the eframe app calls this each frame; the UI tests too).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let start = Instant::now();
        if !self.fonts_set {
            self.fonts_set = true;
            ui.ctx().set_fonts(fonts::definitions());
        }
        self.poll();
        egui::Panel::top("status").show(ui, |ui| self.status_bar(ui));
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                // At most 900 points wide, never wider than the window (a phone's 390: the
                // text wraps there instead of running off the screen).
                ui.set_max_width(ui.available_width().min(900.0));
                self.error_cell(ui);
                let mut requests = Vec::new();
                if self.lesson.enter(&mut self.settings) {
                    requests.push(Request::Restart);
                }
                lesson::panel(ui, &mut self.settings, &mut self.md);
                ui.add_space(6.0);
                // The reader's own scroll, click, touch or key lets go of a step's cell.
                let (now, reader_moved) = ui.ctx().input(|i| {
                    let moved = i.events.iter().any(|e| {
                        matches!(
                            e,
                            egui::Event::PointerButton { .. }
                                | egui::Event::MouseWheel { .. }
                                | egui::Event::Touch { .. }
                                | egui::Event::Key { .. }
                        )
                    });
                    (i.time, moved)
                });
                let focus = self.lesson.take_focus(now, reader_moved);
                let narrow = cells::narrow(ui);
                #[cfg(not(target_arch = "wasm32"))]
                let open_only = self.screenshot.as_ref().and_then(|s| s.cells.clone());
                #[cfg(target_arch = "wasm32")]
                let open_only: Option<Vec<String>> = None;
                for cell in self.cells.iter_mut() {
                    // A screenshot's choice overrides the stored open/closed state.
                    let forced = open_only.as_ref().map(|c| c.iter().any(|c| c == cell.id()));
                    let focused = focus == Some(cell.id());
                    // A header does not wrap: on a phone's width a heading-sized title would
                    // widen every cell below it past the screen, so there it is body-sized.
                    let title = egui::RichText::new(cell.title());
                    let title = if narrow {
                        title.strong()
                    } else {
                        title.heading()
                    };
                    let shown = egui::CollapsingHeader::new(title)
                        .id_salt(cell.id())
                        .default_open(true)
                        .open(forced.or(focused.then_some(true)))
                        .show(ui, |ui| {
                            math::markdown(ui, &mut self.md, cell.explanation());
                            let mut cx = CellCtx {
                                live: &self.live,
                                runner: &mut self.runner,
                                settings: &mut self.settings,
                                md: &mut self.md,
                                requests: &mut requests,
                                lesson: &mut self.lesson,
                                compare: &mut self.compare,
                            };
                            cell.ui(ui, &mut cx);
                        });
                    if focused {
                        shown.header_response.scroll_to_me(Some(egui::Align::Min));
                    }
                    ui.add_space(6.0);
                }
                for r in requests {
                    self.handle(r);
                }
            });
        });
        self.frames
            .push(start, start.elapsed().as_secs_f64() * 1000.0);
        #[cfg(target_arch = "wasm32")]
        {
            let ret = |l: &LiveState| {
                l.mean_return_last20()
                    .map(|r| format!("{r:.1}"))
                    .unwrap_or_else(|| "-".into())
            };
            let mut title = format!(
                "pgae · step {} · return {}",
                self.live.global_step,
                ret(&self.live)
            );
            // The side-by-side pair's progress, for the web test: "· compare plain S R · partial S R".
            if let Some(c) = &self.compare {
                title.push_str(" · compare");
                for (a, name) in c.arms.iter().zip(["plain", "partial"]) {
                    title.push_str(&format!(" {name} {} {}", a.live.global_step, ret(&a.live)));
                }
            }
            web::set_title(&title);
            web::set_hash(&self.settings.to_hash());
        }
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(s) = &mut self.screenshot
            && s.poll(ui.ctx())
        {
            self.screenshot = None;
        }
        ui.ctx().request_repaint();
    }
}

impl eframe::App for PgaeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        PgaeApp::ui(self, ui);
    }

    #[cfg(not(target_arch = "wasm32"))]
    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }
}
