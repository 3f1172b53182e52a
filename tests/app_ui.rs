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
use std::time::{Duration, Instant};

fn harness(app: PgaeApp) -> Harness<'static, PgaeApp> {
    Harness::builder()
        .with_size([1000.0, 2600.0])
        .build_ui_state(|ui, app: &mut PgaeApp| app.ui(ui), app)
}

/// Steps frames until `cond` holds (the trainer runs on its own thread meanwhile).
fn wait_until(h: &mut Harness<'_, PgaeApp>, what: &str, cond: impl Fn(&PgaeApp) -> bool) {
    let t0 = Instant::now();
    while !cond(h.state()) {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}"
        );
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
fn moving_epsilon_reaches_the_trainer_and_the_cell_shows_it() {
    let mut h = harness(PgaeApp::new(Settings::default()));
    wait_until(&mut h, "the first rollout", |a| a.live.latest.is_some());
    let horizon = h.state().settings.horizon;
    assert_eq!(horizon, 32, "CartPole-v1's tuned T");

    set_slider(&mut h, EPS_LABEL, 5.0);
    assert_eq!(h.state().settings.partial, 5);
    let want = Command::SetWindow {
        horizon,
        partial: 5.into(),
    };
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
        (3, 3)
    );
    h.get_by_label_contains("ε must not exceed T, so ε was lowered from 5 to 3");
    let want = Command::SetWindow {
        horizon: 3,
        partial: 3.into(),
    };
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
    let id = h.state().runner.send(Command::SetPartial(1000.into()));
    wait_until(&mut h, "the refusal", |a| a.live.acks.contains_key(&id));
    let ack = &h.state().live.acks[&id];
    let reason = ack.result.clone().unwrap_err();
    assert!(
        reason.contains("epsilon must satisfy 1 <= epsilon <= T"),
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
    let app = PgaeApp::new_paused(Settings::default());
    let mut h = harness(app);
    wait_until(&mut h, "the pause", |a| {
        a.live.acks.values().any(|x| x.command == Command::Pause)
    });
    h.run_steps(4);
    h.snapshot_options(
        "default_layout",
        &egui_kittest::SnapshotOptions::new().max_failed_pixels(4000),
    );
}
