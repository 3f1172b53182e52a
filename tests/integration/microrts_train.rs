//! Training on microRTS: the gridnet policy against the engine's own action masks, a short
//! run of Algorithm 1 with its per-game telemetry, and `pgae eval --vs`. Needs the engine
//! (`bash scripts/fetch-microrts.sh`) and a JVM (`scripts/setup-test-deps.sh`).
#![cfg(feature = "microrts")]

use crate::common::{pgae, text};
use pgae::env::microrts::{ACTION_COMPONENTS, MASK_DIM, MicroRtsConfig, MicroRtsGame};
use pgae::env::{Action, Env, EnvArgs, RenderState};
use pgae::events::{Event, Outcome};
use pgae::ppo::model::ActionKind;
use pgae::ppo::{Agent, DeviceKind, PpoConfig, Preset};
use pgae::trainer::{RunConfig, Status, Trainer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

const ID: &str = "MicroRTS-basesWorkers8x8-vs-WorkerRush";

fn grid_agent(seed: u64) -> Agent {
    Agent::new(
        8 * 8 * 27,
        ActionKind::Gridnet {
            height: 8,
            width: 8,
        },
        64,
        2,
        false,
        seed,
        DeviceKind::Flex,
    )
    .unwrap()
}

fn mask_u8(env: &dyn Env) -> Vec<u8> {
    env.action_mask()
        .expect("microRTS has masks")
        .iter()
        .map(|x| (*x != 0) as u8)
        .collect()
}

/// Every component the engine allows something for gets an allowed value, on every cell,
/// at every step of a game played by the untrained policy: checked against the engine's
/// mask directly (not through the sampler's own bookkeeping).
#[test]
fn sampled_actions_are_valid_under_the_engine_mask() {
    let mut game = MicroRtsGame::new(MicroRtsConfig::from_id(ID, 1).unwrap()).unwrap();
    let agent = grid_agent(3);
    let mut obs = vec![0f32; 8 * 8 * 27];
    game.reset(None, &mut obs).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut checked, mut sources) = (0usize, 0usize);
    for _ in 0..120 {
        let mask = mask_u8(&game);
        let (actions, _) = agent.act(&obs, Some(&mask), &mut rng, false);
        assert_eq!(actions.len(), 64 * 7);
        for cell in 0..64 {
            let m = &mask[cell * MASK_DIM..][..MASK_DIM];
            let mut off = 0;
            sources += game.game().source()[cell] as usize;
            for (k, n) in ACTION_COMPONENTS.into_iter().enumerate() {
                let a = actions[cell * 7 + k];
                assert!(a >= 0.0 && (a as usize) < n && a.fract() == 0.0, "{a}");
                if m[off..off + n].iter().any(|x| *x != 0) {
                    assert_eq!(m[off + a as usize], 1, "cell {cell} component {k}: {a}");
                    checked += 1;
                }
                off += n;
            }
        }
        game.step(Action::MultiDiscrete(&actions), &mut obs)
            .unwrap();
    }
    assert!(
        sources > 20 && checked > 60,
        "{sources} sources, {checked} checked"
    );
}

/// log π(a|s) of the host sampler (f64, per cell) and of the batched tensor loss (the
/// update's) agree on the actions the sampler drew.
#[test]
fn the_samplers_log_probs_are_the_updates() {
    let mut game = MicroRtsGame::new(MicroRtsConfig::from_id(ID, 1).unwrap()).unwrap();
    let agent = grid_agent(5);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (mut obs, mut masks, mut acts, mut lps) = (vec![], vec![], vec![], vec![]);
    let mut o = vec![0f32; 8 * 8 * 27];
    game.reset(None, &mut o).unwrap();
    for _ in 0..40 {
        let m = mask_u8(&game);
        let (a, lp) = agent.act(&o, Some(&m), &mut rng, false);
        obs.extend_from_slice(&o);
        masks.extend_from_slice(&m);
        acts.extend_from_slice(&a);
        lps.extend(lp);
        game.step(Action::MultiDiscrete(&a), &mut o).unwrap();
    }
    let again = agent.log_probs(&obs, &acts, &masks);
    for (i, (a, b)) in lps.iter().zip(&again).enumerate() {
        // Sums over 64 cells × 7 components of log-probabilities (≈ −240 each).
        assert!(
            (a - b).abs() < 2e-3 * a.abs().max(1.0),
            "step {i}: {a} vs {b}"
        );
    }
}

/// Trains `t` to its budget; every event it sent.
fn train_to_end(t: &mut Trainer) -> Vec<Event> {
    let events = t.events();
    let mut got = vec![];
    loop {
        let s = t.step_for(Duration::from_millis(200)).unwrap();
        got.extend(events.drain());
        if s == Status::Finished {
            return got;
        }
    }
}

fn small_run() -> RunConfig {
    let ppo = PpoConfig {
        num_envs: 2,
        horizon: 32,
        partial: pgae::gae::PartialRule::Fixed(16),
        num_minibatches: 2,
        update_epochs: 1,
        total_steps: 256,
        ..PpoConfig::preset(Preset::Microrts)
    };
    let mut run = RunConfig::new(ID, ppo);
    run.env_args = EnvArgs::from([("max_steps".to_string(), "48".to_string())]);
    run
}

/// A short run of Algorithm 1: games end (cut at 48 steps: ties), each episode reports its
/// 6 raw reward sums and outcome, the win rate is a metric, env 0's board is drawn, ε < T
/// carries samples, and a checkpoint resumes over fresh games (the engine has no state to
/// restore) and its policy evaluates.
#[test]
fn a_short_training_run_reports_games_and_the_board() {
    let mut t = Trainer::new(small_run()).unwrap();
    t.render_every = 10;
    let got = train_to_end(&mut t);
    let episodes: Vec<_> = got
        .iter()
        .filter_map(|e| match e {
            Event::Episode(ep) => Some(ep.clone()),
            _ => None,
        })
        .collect();
    assert!(episodes.len() >= 4, "{} episodes", episodes.len());
    for ep in &episodes {
        let names: Vec<&str> = ep.reward_terms.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names[0], "win_loss");
        assert_eq!(names.len(), 6);
        // Cut at max_steps with nobody destroyed: a tie, and a truncation.
        assert_eq!(
            (ep.length, ep.outcome, ep.truncated),
            (48, Some(Outcome::Tie), true)
        );
    }
    let iters: Vec<_> = got
        .iter()
        .filter_map(|e| match e {
            Event::Iteration(m) => Some(m.clone()),
            _ => None,
        })
        .collect();
    assert!(iters.len() >= 4, "{} iterations", iters.len());
    let last = iters.last().unwrap();
    assert_eq!(last.win_rate_last100, Some(0.0));
    assert!(last.value_loss.is_finite() && last.entropy > 0.0);
    assert!(
        iters.iter().any(|m| m.carried_samples > 0),
        "ε < T carries samples"
    );
    let boards = got
        .iter()
        .filter(|e| {
            matches!(e, Event::Frame { state: RenderState::Board { width: 8, height: 8, cells }, .. }
                if cells.iter().any(|c| c[0] == 1 && c[1] == 2) && cells.iter().any(|c| c[0] == 2))
        })
        .count();
    assert!(boards > 0, "env 0's board with both players' units");

    let bytes = t.checkpoint_bytes().unwrap();
    // Resuming restarts the games: the run's counters, policy and RNG come back, the games
    // in progress and the carried samples are dropped and counted.
    let carried = t.state().buffer.carried() as u64;
    let in_progress = t.state().ep_len.iter().filter(|&&l| l > 0).count() as u64;
    assert!(carried > 0 && in_progress > 0, "{carried} {in_progress}");
    // The checkpoint keeps the windows' positions but not the samples a resume drops (the
    // format: magic, version, checksum, then the JSON part's length and the JSON).
    let len = u64::from_le_bytes(bytes[20..28].try_into().unwrap()) as usize;
    let saved: serde_json::Value = serde_json::from_slice(&bytes[28..28 + len]).unwrap();
    let buf = &saved["state"]["buffer"];
    for k in ["obs", "final_obs", "masks", "actions", "reward"] {
        assert_eq!(buf[k].as_array().map(Vec::len), Some(0), "{k} saved");
    }
    let lens: Vec<u64> = buf["len"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(lens.iter().sum::<u64>(), carried);
    let r = Trainer::from_checkpoint(
        &bytes,
        Default::default(),
        pgae::trainer::EventQueue::new(16),
    )
    .expect("a microRTS run resumes over fresh games");
    let fresh = r.resumed_fresh.expect("fresh games said");
    assert_eq!(
        (fresh.dropped_episodes, fresh.dropped_steps),
        (in_progress, carried)
    );
    assert_eq!(r.state().fresh_games, fresh);
    assert_eq!(
        (r.iteration(), r.global_step(), r.episodes()),
        (t.iteration(), t.global_step(), t.episodes())
    );
    assert_eq!(r.state().rng, t.state().rng);
    assert_eq!(r.state().buffer.carried(), 0);
    assert!(r.state().ep_len.iter().all(|&l| l == 0));
    let p = Trainer::policy_from_checkpoint(&bytes).unwrap();
    let args = EnvArgs::from([("max_steps".to_string(), "30".to_string())]);
    let res = p
        .evaluate_on("MicroRTS-basesWorkers8x8-vs-PassiveAI", &args, 2, 1, false)
        .unwrap();
    assert_eq!(res.len(), 2);
    assert!(
        res.iter()
            .all(|e| e.length == 30 && e.outcome == Some(Outcome::Tie))
    );
    // Another map size is refused with the reason.
    let err = p
        .evaluate_on(
            "MicroRTS-basesWorkers16x16-vs-PassiveAI",
            &args,
            1,
            1,
            false,
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("other spaces"), "{err}");
}

/// Self-play beside a bot: a `SelfPlay` game seats the policy as both players (two envs of
/// the trainer, stepped together), a WorkerRush game one; Algorithm 1 runs over the three,
/// every seat's episodes end together at the cut, and evaluating on the self-play id itself
/// is refused with the way to evaluate.
#[test]
fn self_play_games_train_beside_bot_games() {
    let mut run = small_run();
    run.env_id = "MicroRTS-basesWorkers8x8-vs-SelfPlay".into();
    run.ppo.num_envs = 3;
    run.env_args = EnvArgs::from([
        ("max_steps".to_string(), "48".to_string()),
        ("opponents".to_string(), "SelfPlay,WorkerRush".to_string()),
    ]);
    let mut t = Trainer::new(run.clone()).unwrap();
    assert_eq!(t.vec_env().num_envs(), 3);
    assert_eq!(
        t.vec_env().envs().len(),
        2,
        "one self-play game, one bot game"
    );
    assert_eq!((t.vec_env().slot(1), t.vec_env().slot(2)), ((0, 1), (1, 0)));
    let got = train_to_end(&mut t);
    let mut by_env = [0usize; 3];
    for e in &got {
        if let Event::Episode(ep) = e {
            by_env[ep.env] += 1;
            assert_eq!(ep.length, 48);
            assert_eq!(ep.reward_terms.len(), 6);
        }
    }
    assert!(by_env.iter().all(|n| *n >= 1), "{by_env:?}");
    assert_eq!(by_env[0], by_env[1], "the players' episodes end together");
    assert!(
        got.iter()
            .any(|e| matches!(e, Event::Iteration(m) if m.carried_samples > 0))
    );
    let err = t.evaluate(1, 1).unwrap_err().to_string();
    assert!(err.contains("against bots"), "{err}");
    // Seats fill whole games: 4 envs would leave half a self-play game.
    run.ppo.num_envs = 4;
    let err = Trainer::new(run).err().unwrap().to_string();
    assert!(err.contains("give num_envs = 5 or 3"), "{err}");
}

/// The command line: train with environment arguments, then the win/tie/loss table.
#[test]
fn train_then_eval_vs_bots_writes_the_table() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("microrts-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    let o = pgae(&[
        "train",
        "--env",
        ID,
        "--env-arg",
        "max_steps=40",
        "--num-envs",
        "2",
        "--horizon",
        "32",
        "--num-minibatches",
        "2",
        "--update-epochs",
        "1",
        "--total-steps",
        "128",
        "--quiet",
        "--sink",
        "csv",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("win_rate_last100"));
    // config.toml records the env and its arguments (as comments: it stays a `--config`).
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        cfg.starts_with(&format!("# env = \"{ID}\"\n# --env-arg max_steps=40\n")),
        "{cfg}"
    );
    let parsed: pgae::ppo::PpoConfig = toml::from_str(&cfg).unwrap();
    assert_eq!((parsed.num_envs, parsed.horizon), (2, 32));
    let o = pgae(&[
        "eval",
        "--run",
        out.to_str().unwrap(),
        "--vs",
        "PassiveAI,WorkerRush",
        "--games",
        "2",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let s = text(&o);
    assert!(s.contains("PassiveAI") && s.contains("2 games"), "{s}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval-vs.json")).unwrap()).unwrap();
    let rows = rec["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        let n = |k: &str| r[k].as_u64().unwrap();
        assert_eq!(n("wins") + n("ties") + n("losses"), 2, "{r}");
        // The run's max_steps (40) carries over to the evaluation games.
        assert!(r["mean_length"].as_f64().unwrap() <= 40.0, "{r}");
    }
    // The table is written after each bot: killed while it plays a slow second bot (NaiveMCTS
    // thinks 100 ms a move), the first bot's row is on disk, beside the rows of before.
    std::fs::remove_file(out.join("eval-vs.json")).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args([
            "eval",
            "--run",
            out.to_str().unwrap(),
            "--vs",
            "PassiveAI,NaiveMCTS",
        ])
        .args(["--games", "20"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let seen = loop {
        let rec = std::fs::read_to_string(out.join("eval-vs.json")).ok();
        if let Some(rec) = rec.filter(|r| r.contains("PassiveAI")) {
            break rec;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "eval ended before its first row was on disk"
        );
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no row in 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let alive = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        alive,
        "the row was written only when the whole table was done"
    );
    assert!(!seen.contains("NaiveMCTS"), "{seen}");
    let rec: serde_json::Value = serde_json::from_str(&seen).unwrap();
    assert_eq!(rec["rows"].as_array().unwrap().len(), 1, "{rec}");
    // A typo in a bot fails before any game, naming the bots.
    let o = pgae(&[
        "eval",
        "--run",
        out.to_str().unwrap(),
        "--vs",
        "PassiveAI,CoacIA",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("unknown microRTS bot `CoacIA`"),
        "{}",
        text(&o)
    );
    // An unknown environment argument names the ones microRTS takes.
    let o = pgae(&[
        "train",
        "--env",
        ID,
        "--env-arg",
        "maxsteps=40",
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("microRTS takes opponents, max_steps, reward_weights"),
        "{}",
        text(&o)
    );
}

/// `kill -9` in the middle of a microRTS run, then `pgae train --resume`: the run goes on over
/// fresh games from its last checkpoint (iterations and steps continue, the learning rate
/// goes on down its schedule), says what it dropped, and ends at its budget.
#[test]
fn a_killed_microrts_run_resumes_to_its_budget() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("microrts-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    let budget = 1024u64;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args([
            "train",
            "--env",
            ID,
            "--env-arg",
            "max_steps=40",
            "--num-envs",
            "2",
            "--horizon",
            "32",
            "--partial",
            "16",
            "--num-minibatches",
            "2",
            "--update-epochs",
            "1",
            "--total-steps",
            &budget.to_string(),
            "--checkpoint-every",
            "1",
            "--quiet",
            "--sink",
            "csv",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for a few checkpointed iterations, then kill it without warning.
    let t0 = std::time::Instant::now();
    let rows = |p: &std::path::Path| {
        std::fs::read_to_string(p.join("metrics.csv"))
            .map(|s| s.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    while rows(&out) < 4 || !out.join("checkpoint.pgae").exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was killed"
        );
        assert!(t0.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let steps_before = before["total_steps"].as_u64().unwrap();
    assert!(
        steps_before < budget,
        "killed before the end: {steps_before}"
    );
    let o = pgae(&["train", "--resume", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("resumed with fresh games"),
        "the drop is said: {}",
        text(&o)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["complete"], true, "{s}");
    assert!(s["total_steps"].as_u64().unwrap() >= budget, "{s}");
    assert_eq!(s["fresh_games"]["resumes"], 1, "{s}");
    // What was dropped depends on where the kill fell (both games end together at the
    // 40-step cut, so at some checkpoints no game is in progress); the exact counts are
    // checked in-process in `a_short_training_run_reports_games_and_the_board`.
    let dropped = |k: &str| s["fresh_games"][k].as_u64().unwrap();
    assert!(
        dropped("dropped_episodes") <= 2 && dropped("dropped_steps") <= 2 * 32,
        "{s}"
    );
    // metrics.csv: one row per iteration, numbered on from the checkpoint, steps rising,
    // the learning rate going on down its linear schedule (no restart at the resume).
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (ci, cs, cl) = (col("iteration"), col("global_step"), col("learning_rate"));
    let rows: Vec<(u64, u64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[ci].parse().unwrap(),
                f[cs].parse().unwrap(),
                f[cl].parse().unwrap(),
            )
        })
        .collect();
    for (i, w) in rows.windows(2).enumerate() {
        assert_eq!(w[1].0, w[0].0 + 1, "row {i}: iterations {rows:?}");
        assert!(w[1].1 > w[0].1, "row {i}: steps {rows:?}");
        assert!(w[1].2 < w[0].2, "row {i}: learning rate {rows:?}");
    }
    let last = rows.last().unwrap();
    // Linear annealing: lr = lr0 · (1 − iteration / iterations), so the last update's rate
    // is small but the schedule ran over the whole budget, not restarted.
    assert!(last.2 < rows[0].2 * 0.2, "{rows:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A gridnet's depth follows its map: `--init-from` an 8×8 run into a 16×16 run is refused
/// naming both networks, before any weights are loaded.
#[test]
fn init_from_a_map_of_another_size_is_refused_naming_the_networks() {
    let small = Trainer::new(small_run()).unwrap();
    let bytes = small.checkpoint_bytes().unwrap();
    let mut run = small_run();
    run.env_id = "MicroRTS-basesWorkers16x16-vs-WorkerRush".into();
    let mut big = Trainer::new(run).unwrap();
    let err = big
        .warm_start(&bytes, "runs/small")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("gridnet 8×8: 3 levels 27-32-64-128, no padding")
            && err.contains("gridnet 16×16: 4 levels 27-32-64-128-256, no padding")
            && err.contains("same size"),
        "{err}"
    );
}

/// Two runs with the same seed on the same thread pool give the same numbers: the gridnet's
/// convolutions and masked head split over rayon's threads without changing any sum's
/// order from one run to the next (the games themselves are deterministic given the bots).
#[test]
fn a_microrts_run_is_reproducible_on_the_same_threads() {
    let losses = |_: ()| -> Vec<(u64, f32, f32, f32)> {
        let mut t = Trainer::new(small_run()).unwrap();
        train_to_end(&mut t)
            .into_iter()
            .filter_map(|e| match e {
                Event::Iteration(m) => {
                    Some((m.global_step, m.policy_loss, m.value_loss, m.entropy))
                }
                _ => None,
            })
            .collect()
    };
    let (a, b) = (losses(()), losses(()));
    assert!(a.len() >= 4, "{a:?}");
    assert_eq!(a, b);
}

/// A microRTS sweep evaluated against a bot (`pgae sweep eval --vs`, each run's
/// eval-vs.json) and its study on the evaluation win rate and the steps to a 50 % training
/// win rate, reported first.
#[cfg(feature = "report")]
#[test]
fn a_microrts_sweep_is_evaluated_vs_a_bot_and_its_study_reported() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("microrts-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sweep.toml");
    std::fs::write(
        &file,
        format!(
            "env = \"{ID}\"\nnum_envs = 2\nhorizon = 32\npartial = [16, \"T\"]\nseed = [1, 2]\n\
             total_steps = 128\nupdate_epochs = 1\nnum_minibatches = 2\n\
             [env_args]\nmax_steps = \"40\"\n\
             [study]\nhypothesis = \"h\"\nmetric = [\"eval_win_rate\", \"steps_to_win_rate_50\"]\n"
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let r = pgae(&["sweep", f, "--out", o, "--jobs", "1"]);
    assert!(r.status.success(), "{}", text(&r));
    let r = pgae(&["sweep", "eval", o, "--vs", "WorkerRush", "--games", "2"]);
    assert!(r.status.success(), "{}", text(&r));
    assert!(text(&r).contains("evaluated 4 runs"), "{}", text(&r));
    let run = out.join(ID).join("horizon32-partial16").join("seed1");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval-vs.json")).unwrap()).unwrap();
    assert_eq!(rec["rows"][0]["games"], 2);
    // Again: every run has its eval-vs.json, nothing plays.
    let r = pgae(&["sweep", "eval", o, "--vs", "WorkerRush", "--games", "2"]);
    assert!(text(&r).contains("evaluated 0 runs"), "{}", text(&r));
    // A table against another bot keeps the WorkerRush row beside its own.
    let r = pgae(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--vs",
        "PassiveAI",
        "--games",
        "1",
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval-vs.json")).unwrap()).unwrap();
    let bots: Vec<&str> = rec["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["opponent"].as_str().unwrap())
        .collect();
    assert_eq!(bots, ["WorkerRush", "PassiveAI"]);
    let r = pgae(&["report", o]);
    assert!(r.status.success(), "{}", text(&r));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("Metrics `eval_win_rate`, `steps_to_win_rate_50`"),
        "{md}"
    );
    assert!(md.contains("- eval_win_rate: partial = 16 vs T on"), "{md}");
    // The evaluation games against each run's own opponent (WorkerRush; not the PassiveAI
    // row), pooled over the seeds, as the eval-vs.json files count them.
    for cfg in ["horizon32-partial16", "horizon32-partial32"] {
        let wins: Vec<u64> = [1, 2]
            .iter()
            .map(|s| {
                let p = out
                    .join(ID)
                    .join(cfg)
                    .join(format!("seed{s}"))
                    .join("eval-vs.json");
                let rec: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
                rec["rows"][0]["wins"].as_u64().unwrap()
            })
            .collect();
        let row = format!(
            "| `{cfg}` | 2 | 4 | {:.2} [",
            (wins[0] + wins[1]) as f64 / 4.0
        );
        let per = format!(
            "] | {:.2}, {:.2} |",
            wins[0] as f64 / 2.0,
            wins[1] as f64 / 2.0
        );
        let table = &md[md
            .find("Evaluation games against each run's own opponent")
            .unwrap()..];
        let line = table
            .lines()
            .find(|l| l.starts_with(&row))
            .unwrap_or_else(|| panic!("no `{row}` in {md}"));
        assert!(line.ends_with(&per), "{line}");
    }
    // 128 steps: no run has played 100 games, so none reached 50 %: all four censored.
    assert!(
        md.contains("4 of the runs never reached 50 %, counted at their last step"),
        "{md}"
    );
}
