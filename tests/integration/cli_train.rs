//! `pgae train`, `pgae eval`, `pgae envs` as a user runs them.

use std::path::Path;

use crate::common::{pgae, text};

#[test]
fn train_writes_the_run_folder_and_resume_continues_it() {
    let dir = tempdir("train");
    let out = dir.join("run");
    let o = pgae(&[
        "train",
        "--env",
        "CartPole-v1",
        "--total-steps",
        "3000",
        "--horizon",
        "64",
        "--partial",
        "16",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for f in [
        "metrics.csv",
        "summary.json",
        "checkpoint.pgae",
        "config.toml",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "env",
        "total_steps",
        "episodes",
        "mean_return_last20",
        "wall_s",
        "sps",
    ] {
        assert!(summary.get(k).is_some(), "summary.json lacks {k}");
    }
    assert_eq!(summary["env"], "CartPole-v1");
    assert_eq!(
        (summary["horizon"].as_u64(), summary["partial"].as_u64()),
        (Some(64), Some(16))
    );
    let steps = summary["total_steps"].as_u64().unwrap();
    assert!(steps >= 3000);
    let rows = std::fs::read_to_string(out.join("metrics.csv"))
        .unwrap()
        .lines()
        .count();
    // Same folder again without --resume: refused, nothing overwritten.
    let o = pgae(&[
        "train",
        "--total-steps",
        "3000",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("--resume"), "{}", text(&o));
    // Resume to a larger total: the metrics grow, the first rows stay.
    let o = pgae(&[
        "train",
        "--resume",
        out.to_str().unwrap(),
        "--total-steps",
        "6000",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["total_steps"].as_u64().unwrap() >= 6000);
    assert!(
        std::fs::read_to_string(out.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
            > rows
    );
    // A new run from this run's policy (--init-from): recorded in its summary.
    let warm = dir.join("warm");
    let o = pgae(&[
        "train",
        "--init-from",
        out.to_str().unwrap(),
        "--total-steps",
        "1000",
        "--out",
        warm.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("starting from the policy of"),
        "{}",
        text(&o)
    );
    let w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(warm.join("summary.json")).unwrap()).unwrap();
    assert_eq!(w["init_from"]["source"], out.to_str().unwrap());
    assert_eq!(w["init_from"]["global_step"], summary["total_steps"]);
    let o = pgae(&[
        "train",
        "--init-from",
        dir.join("nothing").to_str().unwrap(),
        "--out",
        dir.join("warm2").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("name a finished run's folder"),
        "{}",
        text(&o)
    );
    let o = pgae(&[
        "train",
        "--env",
        "Pendulum-v1",
        "--init-from",
        out.to_str().unwrap(),
        "--out",
        dir.join("warm3").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("observation size 4 vs 3"), "{}", text(&o));
    assert!(
        !dir.join("warm3").exists(),
        "no run folder for a run that cannot start"
    );
    // Eval runs the saved policy.
    let o = pgae(&["eval", "--run", out.to_str().unwrap(), "--episodes", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("over 2 episodes"));
    // A corrupt checkpoint is refused with the reason.
    let ck = out.join("checkpoint.pgae");
    let mut b = std::fs::read(&ck).unwrap();
    let k = b.len() - 100;
    b[k] ^= 1;
    std::fs::write(&ck, b).unwrap();
    let o = pgae(&["eval", "--run", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).contains("checksum mismatch"), "{}", text(&o));
    let o = pgae(&["eval", "--run", dir.join("nothing").to_str().unwrap()]);
    assert!(
        text(&o).contains("is this a pgae run folder"),
        "{}",
        text(&o)
    );
    // So is a --resume of a folder that is not there (nothing is created).
    let o = pgae(&["train", "--resume", dir.join("nothing").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).contains("no such folder"), "{}", text(&o));
    assert!(!dir.join("nothing").exists());
}

#[test]
fn bad_hyperparameters_are_refused_before_training() {
    let o = pgae(&[
        "train",
        "--horizon",
        "16",
        "--partial",
        "32",
        "--out",
        "/tmp/never",
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("partial = 32 with T = 16"),
        "{}",
        text(&o)
    );
    let o = pgae(&["train", "--env", "Nope-v1", "--quiet"]);
    assert!(!o.status.success());
    let dir = tempdir("cfg");
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, "horizn = 12\n").unwrap();
    let o = pgae(&["train", "--config", cfg.to_str().unwrap(), "--quiet"]);
    assert!(text(&o).contains("horizn"), "{}", text(&o));
}

/// #47: typos that would allocate without bound are refused at once, naming the field and
/// the fix, before any environment or buffer exists (each had run the machine out of memory:
/// `num_envs = 100000000` reached 4 GB in 12 s, `hidden = 100000` 1.4 GB in 18 s); a setting
/// inside the bounds that still cannot fit gets the memory estimate and this machine's size.
#[test]
fn settings_that_cannot_fit_are_refused_before_allocating() {
    let dir = tempdir("huge");
    for (field, says) in [
        (
            "num_envs = 100000000",
            "num_envs = 100000000 is above pgae's limit",
        ),
        ("hidden = 100000", "hidden = 100000 is above pgae's limit"),
        (
            "horizon = 100000000\npartial = 1",
            "horizon = 100000000 is above pgae's limit",
        ),
        (
            "num_envs = 16384\nhorizon = 1048576",
            "for the rollout buffer",
        ),
        (
            "hidden = 16384\nlayers = 64",
            "for the networks and Adam's state",
        ),
    ] {
        let cfg = dir.join("c.toml");
        std::fs::write(&cfg, field).unwrap();
        let start = std::time::Instant::now();
        let o = pgae(&[
            "train",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.join("run").to_str().unwrap(),
            "--quiet",
        ]);
        let t = text(&o);
        assert!(!o.status.success(), "{field}: {t}");
        assert!(t.contains(says), "{field}: {t}");
        // Refused, not tried: well under the seconds an allocation of that size would take.
        assert!(
            start.elapsed().as_secs() < 60,
            "{field}: {:?}",
            start.elapsed()
        );
        if says.contains("for the") {
            assert!(t.contains("this machine has"), "{field}: {t}");
        }
    }
}

#[test]
fn envs_lists_every_registered_env() {
    let o = pgae(&["envs"]);
    assert!(o.status.success());
    let t = text(&o);
    for id in [
        "CartPole-v1",
        "Pendulum-v1",
        "MountainCarContinuous-v0",
        "SparseChain-v0",
    ] {
        assert!(t.contains(id));
    }
}

fn tempdir(name: &str) -> std::path::PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The `ndarray` feature (burn-ndarray, a default feature natively) really trains: CartPole on
/// `--device ndarray` (burn's composed operations, not the fused Flex ones) learns beyond a
/// random policy (mean return ≈ 22), and `--partial T` is taken as ε = T.
#[cfg(feature = "ndarray")]
#[test]
fn the_ndarray_device_trains_cartpole_with_partial_t() {
    let dir = tempdir("ndarray");
    let out = dir.join("run");
    let o = pgae(&[
        "train",
        "--env",
        "CartPole-v1",
        "--device",
        "ndarray",
        "--total-steps",
        "20000",
        "--horizon",
        "32",
        "--partial",
        "T",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["partial"].as_u64(),
        Some(32),
        "--partial T at T = 32"
    );
    let best = summary["best_mean_return_last20"].as_f64().unwrap();
    assert!(
        best > 60.0,
        "ndarray run did not learn: best mean return {best}"
    );
}

/// `--cpu-budget-s`: a run with a step budget it cannot reach stops once it has used its CPU
/// seconds, says so in summary.json (complete, cpu_s ≥ the budget, fewer steps than the
/// target), and resuming with a larger budget continues it; a negative budget is refused
/// naming the fix.
#[test]
fn a_cpu_budget_ends_a_run_and_a_larger_one_continues_it() {
    let dir = tempdir("cpu-budget");
    let out = dir.join("run");
    let read = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    };
    let o = pgae(&[
        "train",
        "--env",
        "CartPole-v1",
        "--total-steps",
        "100000000",
        "--cpu-budget-s",
        "1.5",
        "--horizon",
        "64",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let s = read();
    assert_eq!(s["complete"], true, "{s}");
    assert_eq!(s["cpu_budget_s"].as_f64(), Some(1.5));
    let (cpu, steps) = (
        s["cpu_s"].as_f64().unwrap(),
        s["total_steps"].as_u64().unwrap(),
    );
    assert!(cpu >= 1.5, "stopped at {cpu} CPU seconds");
    assert!(steps > 0 && steps < 100_000_000, "{steps} steps");
    let o = pgae(&[
        "train",
        "--resume",
        out.to_str().unwrap(),
        "--cpu-budget-s",
        "3",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let s = read();
    assert_eq!(s["complete"], true, "{s}");
    assert!(s["cpu_s"].as_f64().unwrap() >= 3.0, "{s}");
    assert!(s["total_steps"].as_u64().unwrap() > steps, "{s}");
    let o = pgae(&[
        "train",
        "--env",
        "CartPole-v1",
        "--cpu-budget-s=-1",
        "--out",
        dir.join("bad").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("cpu_budget_s must be"), "{}", text(&o));
}
