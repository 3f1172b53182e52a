//! The desktop window: `run_native` (eframe), and the screenshot hook `scripts/screenshot.sh`
//! drives through the environment.

use super::*;

/// `PGAE_SCREENSHOT=app.png PGAE_SCREENSHOT_AFTER=20 pgae app`: after that many seconds the
/// app captures its own window (`ViewportCommand::Screenshot`, which works under Xvfb where
/// grabbing the X display may not), writes the PNG and closes (scripts/screenshot.sh).
pub(super) struct Screenshot {
    pub(super) path: std::path::PathBuf,
    pub(super) at: Instant,
    pub(super) requested: bool,
    /// `PGAE_SCREENSHOT_CELLS=controls,rollout`: open only these cells (by id).
    pub(super) cells: Option<Vec<String>>,
}

impl Screenshot {
    pub(super) fn from_env() -> Option<Self> {
        let path = std::env::var_os("PGAE_SCREENSHOT")?;
        let after: f64 = std::env::var("PGAE_SCREENSHOT_AFTER")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(10.0);
        Some(Self {
            path: path.into(),
            at: Instant::now() + std::time::Duration::from_secs_f64(after),
            requested: false,
            cells: std::env::var("PGAE_SCREENSHOT_CELLS")
                .ok()
                .map(|c| c.split(',').map(str::to_string).collect()),
        })
    }

    /// Returns true when done (written or failed).
    pub(super) fn poll(&mut self, ctx: &egui::Context) -> bool {
        if !self.requested {
            if Instant::now() >= self.at {
                ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(Default::default()));
                self.requested = true;
            }
            return false;
        }
        let image = ctx.input(|i| {
            i.raw.events.iter().find_map(|e| match e {
                egui::Event::Screenshot { image, .. } => Some(image.clone()),
                _ => None,
            })
        });
        let Some(image) = image else { return false };
        let [w, h] = image.size;
        let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
        match image::save_buffer(
            &self.path,
            &bytes,
            w as u32,
            h as u32,
            image::ColorType::Rgba8,
        ) {
            Ok(()) => eprintln!("screenshot written to {}", self.path.display()),
            Err(e) => eprintln!("cannot write {}: {e}", self.path.display()),
        }
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        true
    }
}

/// Opens the notebook window.
pub fn run_native(hash: Option<&str>, sweep: Option<&std::path::Path>) -> Result<(), String> {
    let hash = hash.map(|h| h.trim_start_matches('#').to_string());
    let sweep = sweep.map(|p| p.to_path_buf());
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("pgae: partial GAE lab")
            .with_inner_size([1000.0, 900.0]),
        ..Default::default()
    };
    eframe::run_native(
        "pgae",
        options,
        Box::new(move |cc| {
            let mut app = PgaeApp::from_creation_context(cc, hash.as_deref());
            if let Some(d) = &sweep {
                app.open_experiment(d);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| {
        format!(
            "cannot open the app window ({e}); on a machine without a display use `pgae train` (headless), or run under Xvfb"
        )
    })
}
