//! The notebook app rendered headless with egui_kittest (wgpu on Mesa's lavapipe in CI):
//! moving the ε slider sends a command that the trainer acknowledges and the cell reports,
//! and the default layout matches its snapshot image.
#![cfg(feature = "app")]

use egui::accesskit::{Action, ActionData, ActionRequest, Role};
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use pgae::app::PgaeApp;
use pgae::app::cells::{EPS_LABEL, T_LABEL};
use pgae::app::settings::Settings;
use pgae::events::Command;
use pgae::ppo::PpoOverrides;
use std::time::{Duration, Instant};

fn harness(app: PgaeApp) -> Harness<'static, PgaeApp> {
    Harness::builder()
        // Tall enough for every cell at once: a notebook taller than the window scrolls to the
        // lesson's step, and a widget scrolled out of view cannot be clicked.
        .with_size([1000.0, 3000.0])
        .build_ui_state(|ui, app: &mut PgaeApp| app.ui(ui), app)
}

/// Steps frames until `cond` holds (the trainer runs on its own thread meanwhile).
fn wait_until(h: &mut Harness<'_, PgaeApp>, what: &str, cond: impl Fn(&PgaeApp) -> bool) {
    let t0 = Instant::now();
    while !cond(h.state()) {
        if t0.elapsed() > Duration::from_secs(120) {
            let a = h.state();
            panic!(
                "timed out waiting for {what} (trainer error: {:?}; failed: {:?}; {} env steps; finished: {}; warnings: {:?})",
                a.runner.error(),
                a.live.failed,
                a.live.global_step,
                a.live.finished,
                a.live.warnings
            );
        }
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
}

fn set_slider(h: &mut Harness<'_, PgaeApp>, label: &str, value: f64) {
    let node = h.get_by_role_and_label(Role::Slider, label);
    let (target_node, target_tree) = node.accesskit_node().locate();
    h.event(egui::Event::AccessKitActionRequest(ActionRequest {
        action: Action::SetValue,
        target_node,
        target_tree,
        data: Some(ActionData::NumericValue(value)),
    }));
    h.step();
    h.step();
}

#[test]
fn moving_partial_reaches_the_trainer_and_the_cell_shows_it() {
    let mut h = harness(PgaeApp::new(Settings::default()));
    wait_until(&mut h, "the first rollout", |a| a.live.latest.is_some());
    let horizon = h.state().settings.horizon;
    assert_eq!(horizon, 32, "CartPole-v1's tuned T");

    set_slider(&mut h, EPS_LABEL, 5.0);
    assert_eq!(h.state().settings.partial, 5);
    let want = Command::Set(PpoOverrides {
        horizon: Some(horizon),
        partial: Some(5.into()),
        ..Default::default()
    });
    wait_until(&mut h, "the trainer's acknowledgement", |a| {
        a.live
            .acks
            .values()
            .any(|x| x.command == want && x.result.is_ok())
    });
    h.step();
    h.get_by_label_contains("T = 32, ε = 5: applied at iteration");
    // The trainer really trains with it: later rollouts carry ε = 5.
    wait_until(&mut h, "a rollout with ε = 5", |a| {
        a.live.latest.as_ref().is_some_and(|r| r.partial == 5)
    });

    // The ε slider cannot exceed T; lowering T below ε lowers ε and says why.
    set_slider(&mut h, T_LABEL, 3.0);
    assert_eq!(
        (h.state().settings.horizon, h.state().settings.partial),
        (3, 3.into())
    );
    h.get_by_label_contains("ε must not exceed T, so ε was lowered from 5 to 3");
    let want = Command::Set(PpoOverrides {
        horizon: Some(3),
        partial: Some(3.into()),
        ..Default::default()
    });
    wait_until(&mut h, "T = 3 acknowledged", |a| {
        a.live
            .acks
            .values()
            .any(|x| x.command == want && x.result.is_ok())
    });
}

#[test]
fn a_refused_command_shows_the_reason() {
    let mut h = harness(PgaeApp::new(Settings::default()));
    wait_until(&mut h, "the first rollout", |a| a.live.latest.is_some());
    // Not reachable through the widgets (they keep ε ≤ T): send it directly as a script would.
    let id = h.state().runner.send(Command::Set(PpoOverrides {
        partial: Some(1000.into()),
        ..Default::default()
    }));
    wait_until(&mut h, "the refusal", |a| a.live.acks.contains_key(&id));
    let ack = &h.state().live.acks[&id];
    let reason = ack.result.clone().unwrap_err();
    assert!(
        reason.contains("partial must satisfy 1 <= partial <= T"),
        "{reason}"
    );
}

#[test]
fn a_failing_trainer_shows_an_error_cell_with_restart() {
    // A NaN reward stops training with an error naming the env; the app must show it.
    let s = Settings {
        learning_rate: f32::NAN,
        ..Default::default()
    };
    let mut h = harness(PgaeApp::new(s));
    wait_until(&mut h, "the error", |a| {
        a.runner.error().is_some() || a.live.failed.is_some()
    });
    h.step();
    h.get_by_label("Training stopped");
    h.get_by_label("Restart training");
    // Events after failure stop; the window stays alive and can restart with good settings.
    h.state_mut().settings = Settings::default();
    h.get_by_label("Restart training").click();
    h.step();
    h.step();
    wait_until(&mut h, "training again", |a| a.live.latest.is_some());
    assert!(h.state().runner.error().is_none());
}

#[test]
fn default_layout_snapshot() {
    // Paused before the first rollout, so the picture does not depend on training speed.
    let mut app = PgaeApp::new_paused(Settings::default());
    app.show_frame_timing = false;
    let mut h = harness(app);
    wait_until(&mut h, "the pause", |a| {
        a.live.acks.values().any(|x| x.command == Command::Pause)
    });
    h.run_steps(4);
    h.snapshot_options(
        "default_layout",
        // With the frame timing hidden nothing in this picture moves between runs: 5 runs on
        // this machine differed by 0 pixels (before, the fps figure alone differed by 78–136,
        // which the old tolerance of 4 000 absorbed along with much more). 500 leaves room for
        // another Mesa build's anti-aliasing of a few glyphs; a moved widget or a new line of
        // text differs by tens of thousands (this cell's new paragraph: 635 030).
        &egui_kittest::SnapshotOptions::new().max_failed_pixels(500),
    );
}

/// A sweep folder made by hand: the grid from a real sweep file, summaries with chosen final
/// returns, and (for one run) a real checkpoint.
fn fake_sweep(dir: &std::path::Path) -> pgae::sweep::Grid {
    let text = r#"
env = "CartPole-v1"
horizon = [16, 32]
partial = [8, "T"]
seed = [1, 3]
total_steps = 2048
"#;
    // Final return = 100 T + (ε = T ? 50 : 0) + seed: cell means are known by hand.
    write_sweep(dir, text, |c| {
        let eps_t = c.config.partial.initial(c.config.horizon) == c.config.horizon;
        100.0 * c.config.horizon as f64 + if eps_t { 50.0 } else { 0.0 } + c.config.seed as f64
    })
}

/// The sweep file `text` expanded into `dir` with a finished summary per cell whose final
/// return is `ret(cell)`.
fn write_sweep(
    dir: &std::path::Path,
    text: &str,
    ret: impl Fn(&pgae::sweep::Cell) -> f64,
) -> pgae::sweep::Grid {
    let grid = pgae::sweep::expand(text).unwrap();
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("sweep.toml"), text).unwrap();
    std::fs::write(dir.join("grid.json"), serde_json::to_string(&grid).unwrap()).unwrap();
    for c in &grid.cells {
        let ret = ret(c);
        let run = dir.join(&c.name);
        std::fs::create_dir_all(&run).unwrap();
        let summary = pgae::experiments::Summary {
            env: c.env.clone(),
            total_steps: 2048,
            target_steps: 2048,
            complete: true,
            episodes: 10,
            iterations: 4,
            mean_return_last20: Some(ret),
            best_mean_return_last20: Some(ret),
            wall_s: 1.0,
            cpu_s: 1.0,
            cpu_budget_s: None,
            sps: 2048.0,
            horizon: c.config.horizon,
            partial: c.config.partial.initial(c.config.horizon),
            partial_rule: c.config.partial.to_string(),
            seed: c.config.seed,
            skipped_minibatches: 0,
            dropped_events: 0,
            init_from: None,
            fresh_games: None,
            build: None,
        };
        std::fs::write(
            run.join("summary.json"),
            serde_json::to_string(&summary).unwrap(),
        )
        .unwrap();
    }
    grid
}

/// The app, paused, with the sweep folder `dir` open in its experiments cell, a few frames in.
/// Paused: a training run's growing plots would move the cells between the frame a node's
/// place is read and the frame its click lands (a click then missed, seen once in CI). Tall
/// enough that the last cell is on screen (clicks land where a node is drawn).
fn sweep_harness(dir: &std::path::Path) -> Harness<'static, PgaeApp> {
    let mut app = PgaeApp::new_paused(Settings::default());
    app.open_experiment(dir);
    let mut h = Harness::builder()
        .with_size([1000.0, 4200.0])
        .build_ui_state(|ui, app: &mut PgaeApp| app.ui(ui), app);
    h.run_steps(3);
    h
}

#[test]
fn experiments_cell_reads_a_sweep_and_opens_a_run_in_the_notebook() {
    let dir = std::env::temp_dir().join(format!("pgae-app-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let grid = fake_sweep(&dir);
    // A real checkpoint for horizon32-partial8/seed3: its config trained for a few steps.
    let cell = grid
        .cells
        .iter()
        .find(|c| c.name == "CartPole-v1/horizon32-partial8/seed3")
        .expect("the grid names its cells as documented");
    let mut t = pgae::trainer::Trainer::new(pgae::trainer::RunConfig::new(
        &cell.env,
        cell.config.clone(),
    ))
    .unwrap();
    // Short slices: CartPole trains the whole 2 048-step budget in well under 50 ms on a fast
    // machine, and a checkpoint of a finished run would have nothing left to continue.
    while t.iteration() < 2 {
        t.step_for(Duration::from_millis(1)).unwrap();
    }
    t.finish_pending_update().unwrap();
    let saved_step = t.global_step();
    assert!(
        saved_step < 2048,
        "the checkpoint is of a finished run (step {saved_step})"
    );
    std::fs::write(
        dir.join(&cell.name).join("checkpoint.pgae"),
        t.checkpoint_bytes().unwrap(),
    )
    .unwrap();

    let mut h = sweep_harness(&dir);
    h.get_by_label_contains("8 runs read: 8 done");
    // Heat map cells: mean over seeds 1 and 3 of 100 T (+ 50 at ε = T) + seed.
    h.get_by_label("1602  (2)"); // T = 16, ε = 8
    h.get_by_label("1652  (2)"); // T = 16, ε = T
    h.get_by_label("3202  (2)"); // T = 32, ε = 8
    h.get_by_label("3252  (2)"); // T = 32, ε = T
    assert!(h.query_by_label("Open in the notebook").is_none());
    h.get_by_label("3202  (2)").click();
    h.run_steps(2);
    h.get_by_label("runs of CartPole-v1/horizon32-partial8");
    // seed 1 has no checkpoint (disabled button), seed 3 has one.
    let buttons: Vec<_> = h.query_all_by_label("Open in the notebook").collect();
    assert_eq!(buttons.len(), 2);
    buttons[1].click();
    h.run_steps(2);
    assert_eq!(h.state().settings.horizon, 32);
    assert_eq!(h.state().settings.partial, 8);
    h.get_by_label_contains("training goes on from its checkpoint");
    // The first rollout after opening continues the saved run (a fresh one starts at 0).
    wait_until(&mut h, "the opened run's first rollout", |a| {
        a.live.latest.is_some()
    });
    let first = h.state().live.latest.as_ref().unwrap();
    assert!(
        first.iteration >= 2 && first.global_step > saved_step,
        "iteration {} at step {}: not the saved run's continuation (saved at step {saved_step})",
        first.iteration,
        first.global_step
    );
    assert_eq!((first.horizon, first.partial), (32, 8));
    assert_eq!(h.state().runner.config().ppo.horizon, 32);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An ablation sweep (`[variant.*]` tables, no T × ε grid) gets the chart by variant, not a
/// heat map: each variant's mean ± 95 % t-interval over its seeds is on screen, computed by
/// hand here (seeds 1 and 3: returns 101, 103 and 201, 203; t(0.975, 1) = 12.706, s/√2 = 1).
#[test]
fn experiments_cell_charts_an_ablation_by_variant() {
    let dir = std::env::temp_dir().join(format!("pgae-app-variants-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let text = r#"
env = "CartPole-v1"
seed = [1, 3]
total_steps = 2048

[variant.noent]
ent_coef = 0.0

[variant.ent2]
ent_coef = 0.02
"#;
    write_sweep(&dir, text, |c| {
        let v = c.values.iter().find(|(k, _)| k == "variant").unwrap();
        (if v.1 == "noent" { 100.0 } else { 200.0 }) + c.config.seed as f64
    });
    let h = sweep_harness(&dir);
    h.get_by_label_contains("4 runs read: 4 done");
    h.get_by_label_contains("final return by variant");
    h.get_by_label("noent: 102.0 ± 12.7 (2 seeds)");
    h.get_by_label("ent2: 202.0 ± 12.7 (2 seeds)");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The mean |B_t| the problem cell prints under its sliders.
fn problem_mean_bias(h: &Harness<'_, PgaeApp>) -> f64 {
    let node = h.get_by_label_contains("mean |B_t| over used steps");
    // AccessKit keeps a Label's text in its value.
    let text = node.accesskit_node().value().unwrap_or_default();
    text.rsplit(' ')
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no number in {text:?}"))
}

#[test]
fn the_problem_cell_switches_the_bootstrap_and_the_bias_grows() {
    // Free exploration: the cell at its own defaults (T = 16, ε = 8).
    let s = Settings {
        lesson: None,
        ..Default::default()
    };
    let mut h = harness(PgaeApp::new_paused(s));
    h.run_steps(2);
    let with_value = problem_mean_bias(&h);
    h.get_by_role_and_label(Role::RadioButton, "zero (the paper's Eq. 12)")
        .click();
    h.run_steps(2);
    let with_zero = problem_mean_bias(&h);
    // A zero bootstrap leaves the whole missing return γV(s_T+1) in B_T (the made-up
    // trajectory's values are ≈ 1.5–2): measured 1.51 against 0.82 with the critic's value.
    assert!(
        with_zero > with_value + 0.5,
        "mean |B_t|: zero {with_zero}, value {with_value}"
    );
    h.get_by_role_and_label(Role::RadioButton, "the critic's value")
        .click();
    h.run_steps(2);
    assert_eq!(problem_mean_bias(&h), with_value);
}

#[test]
fn the_lesson_walks_its_steps_and_sets_each_one_up() {
    // A newcomer's notebook: the lesson at step 1, partial GAE (ε = 16 of T = 32).
    let s = Settings::default();
    assert_eq!((s.lesson, s.horizon, s.partial), (Some(1), 32, 16.into()));
    let mut h = harness(PgaeApp::new_paused(s));
    h.run_steps(2);
    h.get_by_label("Lesson · step 1 of 7");
    // Step 1's claim: one window of T = 64 holds the episode's end, so B_t = 0 everywhere.
    assert_eq!(problem_mean_bias(&h), 0.0);
    let next = |h: &mut Harness<'_, PgaeApp>| {
        h.get_by_label("Next ▶").click();
        h.run_steps(2);
    };
    next(&mut h);
    assert_eq!(h.state().settings.lesson, Some(2));
    h.get_by_label("Lesson · step 2 of 7");
    let cut = problem_mean_bias(&h);
    assert!(cut > 0.1, "windows of 16 cut the episode: mean |B_t| {cut}");
    next(&mut h); // step 3: ε = T = 16
    let plain = problem_mean_bias(&h);
    assert_eq!(plain, cut, "steps 2 and 3 start from the same window");
    next(&mut h); // step 4: ε = 8, the critic's value
    let partial = problem_mean_bias(&h);
    // Step 3's claim: trimming the tail lowers the mean |B_t| of the steps used.
    assert!(partial < plain, "ε 8: {partial}, ε 16: {plain}");
    // Step 4's figures: 0.82 with the critic's value, 1.51 with zero.
    assert_eq!(format!("{partial:.2}"), "0.82");
    h.get_by_role_and_label(Role::RadioButton, "zero (the paper's Eq. 12)")
        .click();
    h.run_steps(2);
    assert_eq!(format!("{:.2}", problem_mean_bias(&h)), "1.51");
    for n in 5..=7 {
        next(&mut h);
        assert_eq!(h.state().settings.lesson, Some(n));
    }
    // Step 5 asks for T = 32, ε = 16: what the notebook already trains with.
    assert_eq!(
        (h.state().settings.horizon, h.state().settings.partial),
        (32, 16.into())
    );
    assert!(h.get_by_label("Next ▶").accesskit_node().is_disabled());
    h.get_by_label("◀ Previous").click();
    h.run_steps(2);
    assert_eq!(h.state().settings.lesson, Some(6));
    h.get_by_label("Free exploration").click();
    h.run_steps(2);
    assert_eq!(h.state().settings.lesson, None);
    h.get_by_label("▶ Start the guided lesson").click();
    h.run_steps(2);
    assert_eq!(h.state().settings.lesson, Some(1));
}

#[test]
fn a_light_theme_and_a_zoom_for_a_projector() {
    let mut h = harness(PgaeApp::new_paused(Settings::default()));
    h.run_steps(2);
    assert_eq!(h.ctx.theme(), egui::Theme::Dark);
    h.get_by_label("light").click();
    h.run_steps(2);
    assert!(h.state().settings.light);
    assert_eq!(h.ctx.theme(), egui::Theme::Light);
    assert!(h.state().settings.to_hash().contains("theme=light"));
    h.get_by_label("A+").click();
    h.run_steps(2);
    assert!(
        (h.ctx.zoom_factor() - 1.1).abs() < 1e-6,
        "{}",
        h.ctx.zoom_factor()
    );
    h.get_by_label("A−").click();
    h.run_steps(2);
    assert!((h.ctx.zoom_factor() - 1.0).abs() < 1e-6);
}

#[test]
fn plain_ppo_and_partial_gae_train_side_by_side() {
    // The lesson's last step: the compare cell trains both arms of the notebook's settings
    // (CartPole, T = 32, ε = 16, seed 1) to the tuned budget, the notebook's run paused.
    // (Taller than the other tests' harness: the compare cell's two plots, trained, are on
    // screen in the picture PGAE_UI_SHOTS saves.)
    let mut h = Harness::builder()
        .with_size([1000.0, 3600.0])
        .build_ui_state(
            |ui, app: &mut PgaeApp| app.ui(ui),
            PgaeApp::new_paused(Settings {
                lesson: Some(7),
                ..Settings::default()
            }),
        );
    wait_until(&mut h, "the pause", |a| {
        a.live.acks.values().any(|x| x.command == Command::Pause)
    });
    let paused_at = h.state().live.global_step;
    h.get_by_label("Lesson · step 7 of 7");
    h.get_by_label("▶ Train both").click();
    h.run_steps(2);
    let t0 = Instant::now();
    while !h.state().compare.as_ref().is_some_and(|c| c.done()) {
        // Two CartPole runs of 100k steps; a loaded 2-core machine runs other tests beside.
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the two runs did not finish"
        );
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    h.run_steps(2);
    let app = h.state();
    let c = app.compare.as_ref().unwrap();
    assert!(c.error().is_none(), "{:?}", c.error());
    let [plain, partial] = &c.arms;
    assert_eq!(plain.config.ppo.partial, 32);
    assert_eq!(partial.config.ppo.partial, 16);
    for a in [plain, partial] {
        assert_eq!(a.config.ppo.seed, 1);
        assert!(
            a.live.global_step >= a.config.ppo.total_steps as u64,
            "{}",
            a.name
        );
        assert!(
            a.live.episodes > 100,
            "{}: {} episodes",
            a.name,
            a.live.episodes
        );
    }
    // What step 7 tells the student: partial GAE's trained positions carry less bias than
    // plain PPO's (it leaves out each window's tail).
    let (bp, np) = plain.trained_bias().expect("plain PPO measured its bias");
    let (bq, nq) = partial
        .trained_bias()
        .expect("partial GAE measured its bias");
    // (CartPole, the last 10 windows of 8 envs: about 2 400 samples over 32 positions, 1 000 over 16.)
    assert!(np > 500 && nq > 500, "samples: {np}, {nq}");
    assert!(bq < bp, "mean |B_t| trained on: partial {bq}, plain {bp}");
    // The notebook's own run stayed paused.
    assert_eq!(app.live.global_step, paused_at);
    // The caveat is on screen beside the numbers, and the summary names both budgets spent.
    h.get_by_label(pgae::app::cells::CAVEAT);
    let summary = c.summary();
    assert!(summary.contains("both budgets spent"), "{summary}");
    h.get_by_label(summary.as_str());
    // PGAE_UI_SHOTS=DIR: the finished comparison as a picture, for a person to look at.
    if let Ok(dir) = std::env::var("PGAE_UI_SHOTS") {
        let img = h.render().expect("the harness renders");
        img.save(std::path::Path::new(&dir).join("compare-trained.png"))
            .unwrap();
    }
}

#[test]
fn the_notebook_fits_a_phone_s_width() {
    // At 390 points (a phone) nothing may widen the notebook past the screen: before, a
    // heading-sized cell title and a row of four sliders (neither wraps) laid every cell out
    // 724 points wide, its text running off the screen (and the environment row's two combo
    // boxes, which do not wrap either, 413).
    let mut h = Harness::builder()
        .with_size([390.0, 3000.0])
        .build_ui_state(
            |ui, app: &mut PgaeApp| app.ui(ui),
            PgaeApp::new_paused(Settings::default()),
        );
    h.run_steps(6);
    let used = h.ctx.globally_used_rect();
    assert!(
        used.width() <= 390.0,
        "the notebook is {} points wide",
        used.width()
    );
}

#[test]
fn each_lesson_step_as_a_reader_sees_it() {
    // One picture per step of the lesson's own panel (its title, what you see, what to try,
    // what to notice, with the typeset inline formulas, and the step's link), the way the
    // notebook draws it at the top: a changed text, a formula that no longer typesets or a
    // moved button shows as a different picture. (The cells a step sets up are checked by
    // the_lesson_walks_its_steps_and_sets_each_one_up; they train, so their pictures move.)
    let mut results = egui_kittest::SnapshotResults::new();
    for n in 1..=pgae::app::lesson::STEPS.len() {
        let settings = Settings {
            lesson: Some(n),
            ..Settings::default()
        };
        let mut h = Harness::builder()
            .with_size([1000.0, 210.0])
            .build_ui_state(
                |ui, (settings, md): &mut (Settings, egui_commonmark::CommonMarkCache)| {
                    ui.ctx().set_fonts(pgae::app::fonts::definitions());
                    pgae::app::lesson::panel(ui, settings, md);
                },
                (settings, egui_commonmark::CommonMarkCache::default()),
            );
        h.run_steps(2);
        h.get_by_label(&format!("Lesson · step {n} of 7"));
        h.snapshot_options(
            format!("lesson_step_{n}"),
            // The same tolerance as the layout snapshot, for the same reason (nothing here
            // moves between runs; another Mesa build may anti-alias a few glyphs otherwise).
            &egui_kittest::SnapshotOptions::new().max_failed_pixels(500),
        );
        results.extend_harness(&mut h);
    }
}
