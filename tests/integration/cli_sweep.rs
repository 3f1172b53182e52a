//! `pgae sweep` and `pgae report` as a user runs them: a small CartPole grid run locally with
//! two jobs, then the report's files checked against the run folders (independently
//! recomputed means), the plots, and `report.rrd` read back with Rerun's own decoder.
#![cfg(feature = "report")]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::common::{pgae, text};

#[test]
fn a_sweep_runs_resumes_and_reports() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grid.toml");
    std::fs::write(
        &file,
        "env = \"CartPole-v1\"\nhorizon = 32\npartial = [16, \"T\"]\nseed = [1, 2]\ntotal_steps = 4000\n\
         [study]\nhypothesis = \"ε = 16 beats ε = T\"\ntest = \"paired_t\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let r = pgae(&["sweep", f, "--out", o, "--jobs", "2"]);
    assert!(r.status.success(), "{}", text(&r));
    // Without a terminal (here, a pipe; a log file in CI) each run's start and end is a line.
    let log = text(&r);
    assert!(
        log.contains("started CartPole-v1/horizon32-partial16/seed1 (1 of 4)"),
        "{log}"
    );
    assert!(
        log.contains("done CartPole-v1/horizon32-partial16/seed1 in "),
        "{log}"
    );
    assert!(log.contains("(4 of 4 done, 0 failed)"), "{log}");
    // Started again, every run is finished: nothing runs.
    let again = pgae(&["sweep", f, "--out", o, "--jobs", "2"]);
    assert!(again.status.success(), "{}", text(&again));
    assert!(text(&again).contains("4 done already"), "{}", text(&again));

    let rep = pgae(&["report", o]);
    assert!(rep.status.success(), "{}", text(&rep));
    // results.csv: one row per run, with the steps of its summary.json.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 4);
    let mut finals: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for r in &rows {
        assert_eq!(r[col("state")], "done");
        let run = &r[col("run")];
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(run).join("summary.json")).unwrap(),
        )
        .unwrap();
        let steps: f64 = r[col("steps")].parse().unwrap();
        assert_eq!(steps, summary["total_steps"].as_f64().unwrap(), "{run}");
        let cfg = run.rsplit_once('/').unwrap().0.to_string();
        finals
            .entry(cfg)
            .or_default()
            .push(r[col("final_return")].parse().unwrap());
    }
    assert_eq!(
        finals.keys().cloned().collect::<Vec<_>>(),
        [
            "CartPole-v1/horizon32-partial16",
            "CartPole-v1/horizon32-partial32"
        ]
    );
    // report.md: the mean over seeds of each configuration, as recomputed from results.csv.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for (cfg, v) in &finals {
        let short = cfg.strip_prefix("CartPole-v1/").unwrap();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| `{short}`")))
            .unwrap_or_else(|| panic!("{md}"));
        assert!(
            line.contains(&format!("| {mean:.1} ±")),
            "{line} (mean {mean:.1})"
        );
    }
    // The declared study comes first: ε = 16 against ε = T, the mean of the seed-matched
    // differences of final return as recomputed from results.csv.
    let by_seed = |cfg: &str| -> BTreeMap<String, f64> {
        rows.iter()
            .filter(|r| r[col("run")].starts_with(cfg))
            .map(|r| {
                (
                    r[col("seed")].clone(),
                    r[col("final_return")].parse().unwrap(),
                )
            })
            .collect()
    };
    let (a, b) = (
        by_seed("CartPole-v1/horizon32-partial16/"),
        by_seed("CartPole-v1/horizon32-partial32/"),
    );
    let diff = a.iter().map(|(s, v)| v - b[s]).sum::<f64>() / a.len() as f64;
    let study = md
        .find("## The declared study")
        .unwrap_or_else(|| panic!("no study section: {md}"));
    assert!(
        study < md.find("## CartPole-v1").unwrap(),
        "the study comes first"
    );
    // The grid is complete: no interim note; the measured bias beside each arm, split at ε = 16.
    assert!(!md.contains("Interim"), "{md}");
    assert!(
        md.contains("### The measured bias beside each arm")
            && md.contains("CartPole-v1, ε′ = 16:"),
        "{md}"
    );
    assert!(md.contains("| horizon32-partial32 | 2 |"), "{md}");
    let line = md
        .lines()
        .find(|l| l.starts_with("- partial = 16 vs T on CartPole-v1"))
        .unwrap_or_else(|| panic!("{md}"));
    assert!(
        line.contains(&format!(": {diff:+.1} [")),
        "{line} (diff {diff:+.1})"
    );
    assert!(
        line.contains("paired t p = ") && line.contains("(2 seed pairs)"),
        "{line}"
    );
    for png in [
        "curves_CartPole-v1",
        "heatmap_CartPole-v1",
        "bias_CartPole-v1",
    ] {
        for ext in ["png", "svg"] {
            let p = out.join("plots").join(format!("{png}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{}",
                p.display()
            );
        }
    }
    // A second stage (a curriculum): each run starts from its same-named first-stage run.
    let stage2 = dir.join("stage2.toml");
    let write2 = |from: &str| {
        std::fs::write(
            &stage2,
            format!(
                "env = \"CartPole-v1\"\nhorizon = 32\npartial = [16, \"T\"]\nseed = [1, 2]\n\
                 total_steps = 1000\ninit_from = \"{from}/{{run}}\"\n"
            ),
        )
        .unwrap()
    };
    let out2 = dir.join("out2");
    write2(&format!("{o}/CartPole-v1"));
    let r = pgae(&[
        "sweep",
        stage2.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", text(&r));
    for run in ["horizon32-partial16/seed1", "horizon32-partial32/seed2"] {
        let read = |d: &Path| -> serde_json::Value {
            serde_json::from_str(
                &std::fs::read_to_string(d.join("CartPole-v1").join(run).join("summary.json"))
                    .unwrap(),
            )
            .unwrap()
        };
        let (first, second) = (read(&out), read(&out2));
        let from = &second["init_from"];
        assert_eq!(from["source"], format!("{o}/CartPole-v1/{run}"), "{second}");
        assert_eq!(from["global_step"], first["total_steps"], "{run}");
        assert_eq!(from["env_id"], "CartPole-v1");
        assert!(
            first.get("init_from").is_none(),
            "stage 1 started from scratch"
        );
    }
    let rep = pgae(&["report", out2.to_str().unwrap()]);
    assert!(rep.status.success(), "{}", text(&rep));
    let md2 = std::fs::read_to_string(out2.join("report.md")).unwrap();
    assert!(md2.contains("Started from trained policies"), "{md2}");
    // A first stage that is not there: refused before anything runs, with the fix.
    write2(&format!("{o}/NoSuch"));
    let out3 = dir.join("out3");
    let r = pgae(&[
        "sweep",
        stage2.to_str().unwrap(),
        "--out",
        out3.to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    assert!(
        text(&r).contains("run the first stage's sweep to the end first"),
        "{}",
        text(&r)
    );
    assert!(!out3.join("CartPole-v1").exists(), "nothing ran");

    // report.rrd: every configuration's mean and band and every run's curve, on env_step.
    #[cfg(feature = "rrd")]
    {
        assert!(md.contains("report.rrd"));
        let bytes = std::fs::read(out.join("report.rrd")).unwrap();
        let mut entities = BTreeSet::new();
        let mut last_mean: BTreeMap<String, (i64, f64)> = BTreeMap::new();
        for msg in re_log_encoding::DecoderApp::decode_lazy(&bytes[..]) {
            let re_log_types::LogMsg::ArrowMsg(_, arrow) = msg.expect("report.rrd decodes") else {
                continue;
            };
            let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).unwrap();
            let e = chunk.entity_path().to_string();
            let Some(steps) = chunk
                .timelines()
                .iter()
                .find(|(n, _)| n.as_str() == "env_step")
                .map(|(_, c)| c.times_raw().to_vec())
            else {
                continue;
            };
            entities.insert(e.clone());
            for id in chunk.components_identifiers().collect::<Vec<_>>() {
                if id.as_str().to_lowercase().contains("scalars") {
                    for (row, vals) in chunk.iter_slices::<f64>(id).enumerate() {
                        let cur = last_mean.entry(e.clone()).or_insert((i64::MIN, 0.0));
                        if steps[row] >= cur.0 {
                            *cur = (steps[row], vals[0]);
                        }
                    }
                }
            }
        }
        for cfg in ["horizon32-partial16", "horizon32-partial32"] {
            for s in ["mean", "ci95_lower", "ci95_upper"] {
                assert!(
                    entities.contains(&format!("/curves/CartPole-v1/{cfg}/{s}")),
                    "{entities:?}"
                );
            }
            for seed in [1, 2] {
                assert!(
                    entities.contains(&format!("/runs/CartPole-v1/{cfg}/seed{seed}")),
                    "{entities:?}"
                );
            }
            let (_, lo) = last_mean[&format!("/curves/CartPole-v1/{cfg}/ci95_lower")];
            let (_, m) = last_mean[&format!("/curves/CartPole-v1/{cfg}/mean")];
            let (_, hi) = last_mean[&format!("/curves/CartPole-v1/{cfg}/ci95_upper")];
            assert!(lo <= m && m <= hi, "{cfg}: {lo} {m} {hi}");
        }
    }
}

/// A sweep folder begun when run folders were named `T32-e16` resumes in them: the finished
/// run is not run again, and grid.json (what the report reads) names the old folder.
#[test]
fn a_sweep_folder_with_the_old_run_names_resumes_in_them() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("legacy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grid.toml");
    std::fs::write(
        &file,
        "env = \"CartPole-v1\"\nhorizon = 32\npartial = 16\nseed = 1\ntotal_steps = 640\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let r = pgae(&["sweep", f, "--out", o, "--jobs", "1"]);
    assert!(r.status.success(), "{}", text(&r));
    let new = out.join("CartPole-v1/horizon32-partial16");
    assert!(new.join("seed1/summary.json").is_file(), "{}", text(&r));
    std::fs::rename(&new, out.join("CartPole-v1/T32-e16")).unwrap();
    let again = pgae(&["sweep", f, "--out", o, "--jobs", "1"]);
    assert!(again.status.success(), "{}", text(&again));
    assert!(text(&again).contains("1 done already"), "{}", text(&again));
    assert!(
        !new.exists(),
        "ran again under the new name: {}",
        text(&again)
    );
    let grid = std::fs::read_to_string(out.join("grid.json")).unwrap();
    assert!(grid.contains("\"CartPole-v1/T32-e16/seed1\""), "{grid}");
}

/// `pgae sweep --backend slurm --dry-run | head` (the listing of 400 job lines): stdout closed before the listing ends. The command ends as
/// usual (exit 0, no panic, no backtrace), as `ls | head` does.
#[test]
fn a_closed_stdout_ends_the_output_not_the_command() {
    use std::process::{Command, Stdio};
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("pipe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grid.toml");
    let seeds: Vec<String> = (1..=200).map(|s| s.to_string()).collect();
    std::fs::write(
        &file,
        format!(
            "env = \"CartPole-v1\"\nhorizon = 32\npartial = [16, \"T\"]\nseed = [{}]\ntotal_steps = 4000\n",
            seeds.join(", ")
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args([
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--backend", "slurm", "--dry-run"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before reading a byte: every write of the child meets a closed pipe.
    drop(child.stdout.take());
    let r = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{:?}: {err}", r.status);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("warning: writing to stdout"), "{err}");
}

#[test]
fn an_ablation_crossed_with_a_key_gets_one_variant_chart_per_value() {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ablation-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ablation.toml");
    std::fs::write(
        &file,
        "env = \"CartPole-v1\"\nbootstrap = [\"zero\", \"value\"]\nseed = [1, 2]\ntotal_steps = 1000\n\
         [variant.plain]\nhorizon = 16\npartial = 16\n[variant.partial]\nhorizon = 16\npartial = 8\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let r = pgae(&["sweep", f, "--out", o, "--jobs", "2"]);
    assert!(r.status.success(), "{}", text(&r));
    let rep = pgae(&["report", o]);
    assert!(rep.status.success(), "{}", text(&rep));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for b in ["zero", "value"] {
        let png = format!("plots/variants_CartPole-v1_bootstrap{b}.png");
        assert!(out.join(&png).is_file(), "{png} missing");
        assert!(md.contains(&format!("bootstrap = {b}]({png})")), "{md}");
    }
    // Not one chart that pools the two bootstraps.
    assert!(!out.join("plots/variants_CartPole-v1.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
