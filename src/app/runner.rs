//! The trainer as the app sees it: commands in, events out, never a wait on the UI thread.
//!
//! Natively a background thread owns the [`Trainer`] and steps it in 20 ms slices; in the
//! browser there are no threads, so the frame loop calls [`Runner::frame_step`] with a time
//! budget per frame. A panic in the trainer thread is caught and kept as an error message
//! (the notebook shows it with a restart button).

use crate::events::{Command, CommandSender, Event, EventQueue};
#[cfg(not(target_arch = "wasm32"))]
use crate::trainer::Status;
use crate::trainer::{RunConfig, Trainer};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Env 0 is drawn every this many of its steps.
const RENDER_EVERY: u64 = 4;

pub struct Runner {
    config: RunConfig,
    commands: CommandSender,
    events: EventQueue,
    error: Arc<Mutex<Option<String>>>,
    #[cfg(not(target_arch = "wasm32"))]
    thread: Option<(
        std::thread::JoinHandle<()>,
        Arc<std::sync::atomic::AtomicBool>,
    )>,
    #[cfg(target_arch = "wasm32")]
    trainer: Option<Trainer>,
    /// A checkpoint the next launch continues from instead of starting `config` afresh.
    checkpoint: Option<Vec<u8>>,
    /// Natively: whether the trainer saves its checkpoint into `runs/app-<env>-seed<seed>/`
    /// (the notebook's run; not the side-by-side comparison's two).
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    saves: bool,
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// The trainer a launch runs: `checkpoint`'s run continued, or `config` from scratch.
fn new_trainer(
    config: RunConfig,
    checkpoint: Option<Vec<u8>>,
    commands: CommandSender,
    events: EventQueue,
) -> Result<Trainer, crate::trainer::TrainError> {
    match checkpoint {
        Some(bytes) => Trainer::from_checkpoint(&bytes, commands, events),
        None => Trainer::with_queues(config, commands, events),
    }
}

impl Runner {
    /// Starts training `config` (natively on its own thread, saving its checkpoint into
    /// `runs/app-<env>-seed<seed>/`).
    pub fn start(config: RunConfig) -> Self {
        Self::launched(config, true)
    }

    /// [`Runner::start`] without a checkpoint on disk (a run that is only watched).
    pub fn start_unsaved(config: RunConfig) -> Self {
        Self::launched(config, false)
    }

    fn launched(config: RunConfig, saves: bool) -> Self {
        let mut r = Self {
            config,
            commands: CommandSender::default(),
            events: EventQueue::new(2048),
            error: Arc::new(Mutex::new(None)),
            #[cfg(not(target_arch = "wasm32"))]
            thread: None,
            #[cfg(target_arch = "wasm32")]
            trainer: None,
            checkpoint: None,
            saves,
        };
        r.launch();
        r
    }

    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    fn set_error(&self, e: String) {
        if let Ok(mut g) = self.error.lock() {
            *g = Some(e);
        }
    }

    #[cfg(not(target_arch = "wasm32"))]
    fn launch(&mut self) {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = Arc::new(AtomicBool::new(false));
        let (config, commands, events, error) = (
            self.config.clone(),
            self.commands.clone(),
            self.events.clone(),
            self.error.clone(),
        );
        let stop2 = stop.clone();
        let checkpoint = self.checkpoint.take();
        let saves = self.saves;
        let handle = std::thread::Builder::new()
            .name("pgae-trainer".into())
            .spawn(move || {
                let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let dir = std::path::PathBuf::from("runs")
                        .join(format!("app-{}-seed{}", config.env_id, config.ppo.seed));
                    let mut t = match new_trainer(config, checkpoint, commands, events) {
                        Ok(t) => t,
                        Err(e) => return Err(e.to_string()),
                    };
                    t.render_every = RENDER_EVERY;
                    if saves && std::fs::create_dir_all(&dir).is_ok() {
                        t.checkpoint_path = Some(dir.join(crate::experiments::CHECKPOINT_FILE));
                    }
                    while !stop2.load(Ordering::Relaxed) {
                        match t.step_for(Duration::from_millis(20)) {
                            Ok(Status::Running) => {}
                            Ok(Status::Paused | Status::Finished) => {
                                std::thread::sleep(Duration::from_millis(15))
                            }
                            Err(e) => return Err(e.to_string()),
                        }
                    }
                    Ok(())
                }));
                let msg = match run {
                    Ok(Ok(())) => None,
                    Ok(Err(e)) => Some(e),
                    Err(p) => Some(format!("the trainer panicked: {}", panic_text(&*p))),
                };
                if let Some(m) = msg
                    && let Ok(mut g) = error.lock()
                {
                    *g = Some(m);
                }
            });
        match handle {
            Ok(h) => self.thread = Some((h, stop)),
            Err(e) => self.set_error(format!("cannot start the trainer thread: {e}")),
        }
    }

    #[cfg(target_arch = "wasm32")]
    fn launch(&mut self) {
        match new_trainer(
            self.config.clone(),
            self.checkpoint.take(),
            self.commands.clone(),
            self.events.clone(),
        ) {
            Ok(mut t) => {
                t.render_every = RENDER_EVERY;
                self.trainer = Some(t);
            }
            Err(e) => self.set_error(e.to_string()),
        }
    }

    /// In the browser: trains for up to `budget` inside this frame. Natively: nothing (the
    /// thread trains).
    pub fn frame_step(&mut self, budget: Duration) {
        #[cfg(target_arch = "wasm32")]
        if let Some(t) = &mut self.trainer {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| t.step_for(budget)));
            match r {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    self.set_error(e.to_string());
                    self.trainer = None;
                }
                Err(p) => {
                    self.set_error(format!("the trainer panicked: {}", panic_text(&*p)));
                    self.trainer = None;
                }
            }
        }
        #[cfg(not(target_arch = "wasm32"))]
        let _ = budget;
    }

    /// Queues a command; returns the id its acknowledgement will carry.
    pub fn send(&self, c: Command) -> u64 {
        self.commands.send(c)
    }

    /// Everything the trainer reported since the last call.
    pub fn poll(&self) -> Vec<Event> {
        self.events.drain()
    }

    pub fn dropped_events(&self) -> u64 {
        self.events.dropped()
    }

    /// Why the trainer stopped (an error or a panic), if it did.
    pub fn error(&self) -> Option<String> {
        self.error.lock().ok().and_then(|g| g.clone())
    }

    /// Stops the current trainer and continues the run saved in `bytes` (a `checkpoint.pgae`)
    /// instead; its configuration becomes this runner's. A file that is no checkpoint is
    /// refused before anything stops; one whose environments cannot be restored (microRTS)
    /// continues over fresh games, as `pgae train --resume` does.
    pub fn open_checkpoint(&mut self, bytes: Vec<u8>) -> Result<&RunConfig, String> {
        let config = Trainer::checkpoint_run_config(&bytes).map_err(|e| e.to_string())?;
        self.checkpoint = Some(bytes);
        self.restart(config);
        Ok(&self.config)
    }

    /// Stops the current trainer and starts `config` from scratch (or from the checkpoint
    /// [`Runner::open_checkpoint`] left).
    pub fn restart(&mut self, config: RunConfig) {
        self.shutdown();
        self.config = config;
        self.commands = CommandSender::default();
        self.events = EventQueue::new(2048);
        self.error = Arc::new(Mutex::new(None));
        self.launch();
    }

    fn shutdown(&mut self) {
        #[cfg(not(target_arch = "wasm32"))]
        if let Some((h, stop)) = self.thread.take() {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            // The thread checks the flag every 20 ms slice; a panicked one has ended already.
            let _ = h.join();
        }
        #[cfg(target_arch = "wasm32")]
        {
            self.trainer = None;
        }
    }
}

impl Drop for Runner {
    fn drop(&mut self) {
        self.shutdown();
    }
}
