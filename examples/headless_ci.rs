//! The CI use case end to end: train CartPole-v1 briefly with partial GAE, stream everything
//! into an .rrd file (no viewer), and print a summary of the advantage bias.
//!
//!     cargo run --release --example headless_ci [-- OUT.rrd]
//!
//! Open the file later with `rerun OUT.rrd` (pip install rerun-sdk==0.36.3).

use pgae::events::Event;
use pgae::gae::{BiasSample, summarize};
use pgae::ppo::PpoConfig;
use pgae::trainer::{RunConfig, Status, Trainer};
use std::time::Duration;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| {
        std::env::temp_dir()
            .join("pgae_headless_ci.rrd")
            .display()
            .to_string()
    });
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.total_steps = 20_000;
    cfg.horizon = 64;
    cfg.partial = 16.into();
    let mut trainer = Trainer::new(RunConfig::new("CartPole-v1", cfg))?;
    trainer.render_every = 10;
    let target = pgae::telemetry::rerun_sink::RerunTarget::Save(out.clone().into());
    let opts = pgae::telemetry::rerun_sink::LogOptions::for_run(
        trainer.config().num_envs,
        trainer.config().horizon,
    );
    let mut rerun = pgae::telemetry::rerun_sink::RerunLogger::new(&target, "CartPole-v1", opts)?;
    // The run's own bias measurement: every iteration's samples (env 0's, per rollout).
    let mut samples: Vec<BiasSample> = vec![];
    let events = trainer.events();
    loop {
        let status = trainer.step_for(Duration::from_millis(100))?;
        for e in events.drain() {
            rerun.log(&e);
            if let Event::Rollout(r) = &e {
                samples.extend(r.env0_bias.iter().copied());
            }
        }
        if status == Status::Finished {
            break;
        }
    }
    rerun.flush();
    let gl = (trainer.config().gamma * trainer.config().gae_lambda) as f64;
    let s = summarize(&samples, trainer.config().horizon, gl);
    println!(
        "CartPole-v1, T = {}, ε = {}: {} steps, {} episodes, mean return of the last 20: {:.1}",
        trainer.config().horizon,
        trainer.partial(),
        trainer.global_step(),
        trainer.episodes(),
        trainer.mean_return_last(20).unwrap_or(f64::NAN)
    );
    println!(
        "B_t over {} used samples of env 0: mean {:+.4}, mean |B_t| {:.4}",
        s.count, s.mean_bias, s.mean_abs_bias
    );
    if let Some(d) = s.fitted_decay {
        println!("fitted decay of |B_t| towards the window start: {d:.4} (γλ = {gl:.4})");
    }
    println!("wrote {out}");
    Ok(())
}
