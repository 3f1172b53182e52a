//! Frame time of the notebook app with and without training, measured in the same process:
//! renders the app headless (egui_kittest + wgpu) for 300 frames with the trainer paused, then
//! 300 frames while it trains on its own thread, and prints per frame: the egui frame (the
//! app's `ui`, layout, tessellation: what the UI thread spends on a real GPU) and the
//! software rendering by Mesa's lavapipe (no GPU here; a real GPU makes that part small).
//!
//!     cargo run --release --example app_frames

use egui_kittest::Harness;
use pgae::app::PgaeApp;
use pgae::app::settings::Settings;
use std::time::{Duration, Instant};

/// (mean frame ms, p99 frame ms, mean render ms)
fn measure(app: PgaeApp, frames: usize) -> (f64, f64, f64) {
    let mut h = Harness::builder()
        .with_size([1000.0, 1600.0])
        .wgpu()
        .build_ui_state(|ui, app: &mut PgaeApp| app.ui(ui), app);
    // Warm-up: let the trainer produce its first rollouts, fonts get cached.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        h.step();
        let _ = h.render();
    }
    let mut render = 0.0;
    let mut ms: Vec<f64> = (0..frames)
        .map(|_| {
            let t = Instant::now();
            h.step();
            let frame = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let _ = h.render();
            render += t.elapsed().as_secs_f64() * 1e3;
            frame
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    let mean = ms.iter().sum::<f64>() / ms.len() as f64;
    (mean, ms[(ms.len() * 99) / 100], render / frames as f64)
}

fn main() {
    let (idle, idle99, idle_r) = measure(PgaeApp::new_paused(Settings::default()), 300);
    let (busy, busy99, busy_r) = measure(PgaeApp::new(Settings::default()), 300);
    println!("egui frame time (ms, mean / p99; 300 frames, 1000x1600 px), software render apart:");
    println!(
        "  trainer paused  : {idle:.2} / {idle99:.2}  (= {:.0} fps budget)  render {idle_r:.1}",
        1e3 / idle
    );
    println!(
        "  trainer running : {busy:.2} / {busy99:.2}  (= {:.0} fps budget)  render {busy_r:.1}",
        1e3 / busy
    );
    println!("  ratio running/paused: {:.2}x", busy / idle);
}
