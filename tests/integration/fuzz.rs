//! #47: every reader fuzzed. Each target takes valid inputs (the repository's own files, or a
//! checkpoint this test writes) and feeds the reader thousands of mutations of them (bit
//! flips, random bytes, deletions, insertions, duplicated and removed lines, truncations) and
//! arbitrary bytes. The reader must not panic and must not hang (a time bound per case), and
//! either parse or say what is wrong (a non-empty error, naming the file where the reader
//! knows it). Seeded, so a failure reproduces: the failing input is written to the target's
//! tmp folder and named in the message.
//!
//! The test command runs each target for `PGAE_FUZZ_SECONDS` (default 2) seconds and at least
//! [`MIN_CASES`] cases;
//! `scripts/fuzz.sh` runs them longer and prints cases/s and failures per target.

use pgae::ppo::PpoConfig;
use pgae::trainer::{CommandSender, EventQueue, RunConfig, Trainer};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Each target runs at least this many cases, however short its time (#47: "some thousands
/// of cases each within the test command's budget"; the slowest target, a process per case,
/// runs 170–290 cases/s on a 2-core machine).
const MIN_CASES: usize = 1000;

fn budget() -> Duration {
    let s: f64 = std::env::var("PGAE_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    Duration::from_secs_f64(s)
}

/// One mutation of `base`: a few edits of random kinds, or (one case in eight) arbitrary bytes.
fn mutate(rng: &mut SmallRng, base: &[u8]) -> Vec<u8> {
    if rng.random_ratio(1, 8) || base.is_empty() {
        let n = rng.random_range(0..256);
        return (0..n).map(|_| rng.random()).collect();
    }
    let mut v = base.to_vec();
    for _ in 0..rng.random_range(1..4) {
        if v.is_empty() {
            break;
        }
        let i = rng.random_range(0..v.len());
        match rng.random_range(0..8) {
            0 => v[i] ^= 1 << rng.random_range(0..8),
            1 => v[i] = rng.random(),
            2 => {
                let j = (i + rng.random_range(1..64)).min(v.len());
                v.drain(i..j);
            }
            3 => {
                let ins: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                v.splice(i..i, ins);
            }
            4 => v.truncate(i),
            5 => {
                // A digit run replaced by a huge number (the typo that allocates).
                let big = ["99999999999", "18446744073709551615", "-1", "1e308", "NaN"];
                let s = big[rng.random_range(0..big.len())].as_bytes();
                v.splice(i..i, s.iter().copied());
            }
            // Whole lines: one removed or one duplicated (text formats' fields).
            6 | 7 => {
                let text = String::from_utf8_lossy(&v).into_owned();
                let mut lines: Vec<&str> = text.lines().collect();
                if lines.is_empty() {
                    continue;
                }
                let k = rng.random_range(0..lines.len());
                if rng.random_bool(0.5) {
                    lines.remove(k);
                } else {
                    lines.insert(k, lines[k]);
                }
                v = lines.join("\n").into_bytes();
            }
            _ => unreachable!(),
        }
    }
    v
}

/// Runs `read` on mutations of `bases` for the budget; returns (cases, failures as text).
fn fuzz(
    name: &str,
    seed: u64,
    bases: &[Vec<u8>],
    mut read: impl FnMut(&[u8]) -> Result<(), String>,
) -> usize {
    assert!(!bases.is_empty(), "{name}: no valid input to start from");
    let mut rng = SmallRng::seed_from_u64(seed);
    let (start, budget) = (Instant::now(), budget());
    let mut cases = 0;
    // Every valid input parses as it is.
    for b in bases {
        if let Err(e) = read(b) {
            panic!("{name}: a valid input is refused: {e}");
        }
    }
    while start.elapsed() < budget || cases < MIN_CASES {
        let base = &bases[rng.random_range(0..bases.len())];
        let input = mutate(&mut rng, base);
        let t = Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(|| read(&input)));
        let took = t.elapsed();
        let failure = match outcome {
            Err(_) => Some("panicked".to_string()),
            Ok(Err(e)) if e.trim().is_empty() => Some("an empty error".to_string()),
            _ if took > Duration::from_secs(5) => Some(format!("took {took:?}")),
            _ => None,
        };
        if let Some(f) = failure {
            let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
            std::fs::create_dir_all(&dir).unwrap();
            let file = dir.join(format!("{name}-{cases}"));
            std::fs::write(&file, &input).unwrap();
            panic!("{name}: case {cases} {f}; input in {}", file.display());
        }
        cases += 1;
    }
    eprintln!(
        "fuzz {name}: {cases} cases, 0 failures, {:.0} cases/s",
        cases as f64 / start.elapsed().as_secs_f64()
    );
    cases
}

fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    v
}

fn read_all(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// A `--config` file and the env files under `configs/`: parsed onto the defaults, then
/// validated (a value out of range is an error, not a panic or an allocation).
#[test]
fn fuzz_config_files() {
    let mut bases = read_all(&files("configs", "toml"));
    bases.extend(read_all(&files("configs/presets", "toml")));
    fuzz("config", 1, &bases, |b| {
        let text = String::from_utf8_lossy(b);
        // `base = "paper"` is a preset file's own key.
        let text: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("base"))
            .collect::<Vec<_>>()
            .join("\n");
        match PpoConfig::default().merge_toml(&text) {
            Ok(c) => {
                let _ = c.validate();
                Ok(())
            }
            Err(e) => Err(e),
        }
        .or_else(|e| if e.is_empty() { Err(e) } else { Ok(()) })
    });
}

/// Sweep files (`[study]`, `[variant.*]`, `init_from`, `order`): every shipped one, mutated.
#[test]
fn fuzz_sweep_files() {
    let mut paths = files("examples/sweeps", "toml");
    for e in std::fs::read_dir(Path::new(ROOT).join("results")).unwrap() {
        let p = e.unwrap().path().join("sweep.toml");
        // MuJoCo grids expand only with the feature; the others are fuzzed everywhere.
        let text = std::fs::read_to_string(&p).unwrap_or_default();
        if p.exists() && (cfg!(feature = "mujoco") || !text.contains("-v5")) {
            paths.push(p);
        }
    }
    paths.retain(|p| {
        cfg!(feature = "mujoco") || !std::fs::read_to_string(p).unwrap().contains("-v5")
    });
    let bases = read_all(&paths);
    fuzz("sweep", 2, &bases, |b| {
        match pgae::sweep::expand(&String::from_utf8_lossy(b)) {
            Ok(g) => {
                assert!(!g.cells.is_empty(), "an accepted grid has cells");
                Ok(())
            }
            Err(e) if e.is_empty() => Err(e),
            Err(_) => Ok(()),
        }
    });
}

/// A copy of a committed sweep folder (grid.json and one run's files) in a fresh folder.
fn sweep_copy(tag: &str) -> (PathBuf, String) {
    let src = Path::new(ROOT).join("results/sparsechain-partial");
    let dst =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir_all(&dst).unwrap();
    std::fs::copy(src.join("grid.json"), dst.join("grid.json")).unwrap();
    let grid = pgae::experiments::load_grid(&dst).unwrap();
    let run = grid
        .cells
        .iter()
        .find(|c| src.join(&c.name).join("summary.json").exists())
        .expect("a finished run")
        .name
        .clone();
    std::fs::create_dir_all(dst.join(&run)).unwrap();
    for f in ["summary.json", "metrics.csv", "bias.json", "config.toml"] {
        let from = src.join(&run).join(f);
        if from.exists() {
            std::fs::copy(from, dst.join(&run).join(f)).unwrap();
        }
    }
    (dst, run)
}

/// The files `pgae report` and the app's Experiments cell read back, one at a time mutated
/// in a real sweep folder: grid.json (an error naming it), summary.json (the run is said to
/// be unreadable, with why, never "no summary yet"), metrics.csv and bias.json (said too).
#[test]
fn fuzz_sweep_folder_files() {
    for (k, file) in ["grid.json", "summary.json", "metrics.csv", "bias.json"]
        .into_iter()
        .enumerate()
    {
        let (dir, run) = sweep_copy(&file.replace('.', "-"));
        let path = if file == "grid.json" {
            dir.join(file)
        } else {
            dir.join(&run).join(file)
        };
        let base = std::fs::read(&path).unwrap();
        fuzz(file, 10 + k as u64, &[base], |b| {
            std::fs::write(&path, b).unwrap();
            match pgae::experiments::Experiment::read(&dir) {
                Ok(exp) => {
                    if file == "summary.json" {
                        let read = exp.runs.iter().any(|r| r.name == run);
                        let said = exp.unreadable.iter().any(|u| u.contains("summary.json"));
                        assert!(read != said, "a run is read or said to be unreadable");
                        assert!(
                            !exp.missing.contains(&run),
                            "an unreadable summary is not 'missing'"
                        );
                    }
                    Ok(())
                }
                Err(e) if e.contains("grid.json") => Ok(()),
                Err(e) => Err(format!("an error that does not name the file: {e}")),
            }
        });
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// fnv1a, as the checkpoint's checksum: a mutated body is signed again so that the reader is
/// fuzzed past the checksum, into the lengths, the state and the networks' bytes.
fn fnv1a(data: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in data {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn signed(mut bytes: Vec<u8>) -> Vec<u8> {
    if bytes.len() >= 20 {
        let sum = fnv1a(&bytes[20..]);
        bytes[12..20].copy_from_slice(&sum.to_le_bytes());
    }
    bytes
}

/// `checkpoint.pgae` is untrusted input: mutated (and signed again, so the checksum does not
/// stop every case), it is refused with a reason or loaded, never a panic; a part's length
/// that claims 2⁶⁰ bytes is refused before anything is allocated.
#[test]
fn fuzz_checkpoints() {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.num_envs = 2;
    cfg.horizon = 16;
    // ε < T, so the checkpoint carries samples in its buffer.
    cfg.partial = pgae::gae::PartialRule::Fixed(8);
    cfg.total_steps = 64;
    cfg.hidden = 8;
    let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
    while !t.budget_reached() {
        t.step_for(Duration::from_millis(20)).unwrap();
    }
    let bytes = t.checkpoint_bytes().unwrap();
    let load = |b: &[u8]| -> Result<(), String> {
        match Trainer::from_checkpoint(b, CommandSender::default(), EventQueue::new(8)) {
            Ok(_) => Ok(()),
            Err(e) if e.to_string().trim().is_empty() => Err(String::new()),
            Err(_) => Ok(()),
        }
    };
    // The state part's length, claimed as 2⁶⁰: refused at once, as truncated.
    let mut huge = bytes.clone();
    huge[20..28].copy_from_slice(&(1u64 << 60).to_le_bytes());
    let e = Trainer::checkpoint_run_config(&signed(huge))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    // A configuration inside that claims networks far larger than the weights the file holds
    // (hidden = 16384: ≈ 2 GB of weights, 10 GB with Adam's state, which this machine's memory
    // would allow): refused before they are built.
    let n = u64::from_le_bytes(bytes[20..28].try_into().unwrap()) as usize;
    let mut json: serde_json::Value = serde_json::from_slice(&bytes[28..28 + n]).unwrap();
    json["state"]["run"]["ppo"]["hidden"] = 16384.into();
    let state = serde_json::to_vec(&json).unwrap();
    let mut edited = bytes[..20].to_vec();
    edited.extend_from_slice(&(state.len() as u64).to_le_bytes());
    edited.extend_from_slice(&state);
    edited.extend_from_slice(&bytes[28 + n..]);
    let e = Trainer::from_checkpoint(
        &signed(edited),
        CommandSender::default(),
        EventQueue::new(8),
    )
    .err()
    .expect("refused")
    .to_string();
    assert!(
        e.contains("hidden = 16384") && e.contains("refused before building its networks"),
        "{e}"
    );
    fuzz("checkpoint", 20, &[bytes], |b| {
        let b = signed(b.to_vec());
        load(&b)?;
        let _ = Trainer::checkpoint_run_config(&b);
        Ok(())
    });
}

/// The page's and the app's URL hash (`#env=…&horizon=…&partial=…`): any string gives the
/// defaults or a consistent setting (ε ≤ T), never a panic.
#[cfg(feature = "app")]
#[test]
fn fuzz_url_hash() {
    use pgae::app::settings::Settings;
    let bases = [
        "#env=CartPole-v1&horizon=64&partial=16&gamma=0.99&gae_lambda=0.95&seed=3".to_string(),
        "#env=Pendulum-v1&T=128&eps=auto&preset=paper".to_string(),
        "lesson=3&env=SparseChain-v0&horizon=32".to_string(),
    ];
    let bases: Vec<Vec<u8>> = bases.iter().map(|s| s.as_bytes().to_vec()).collect();
    fuzz("url-hash", 30, &bases, |b| {
        if let Some(s) = Settings::from_hash(&String::from_utf8_lossy(b)) {
            assert!(s.partial.clamped(s.horizon) == s.partial, "ε ≤ T: {s:?}");
            assert!(s.horizon >= 1);
        }
        Ok(())
    });
}

/// `pgae gae`'s CSV (a reader in the binary, reached through the command): each case is the
/// binary run on the mutated file from standard input. It must exit 0 (a table) or 2 with an
/// `error: …` that says what is wrong (the line and column where it is one), never panic
/// (exit 101) or hang.
#[test]
fn fuzz_gae_csv() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let bases = read_all(&[Path::new(ROOT).join("examples/rollout.csv")]);
    fuzz("gae-csv", 40, &bases, |b| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_pgae"))
            .args(["gae", "-T", "8", "-e", "4", "-"])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run pgae: {e}"))?;
        // The reader may stop reading early (an error on line 1): a broken pipe is fine.
        let _ = child.stdin.take().unwrap().write_all(b);
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > Duration::from_secs(10) {
                let _ = child.kill();
                return Err("pgae gae hung (killed after 10 s)".into());
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let err = crate::common::stderr_of(&mut child);
        match status.code() {
            Some(0) => Ok(()),
            // An error is one `error: …` line that says what is wrong.
            Some(1 | 2) if err.trim_start().starts_with("error:") && err.len() > 10 => Ok(()),
            // Reported as the harness's failure (a panic: it saves the input).
            Some(c) => panic!("pgae gae exited {c}: {err}"),
            None => Err(format!("pgae gae was killed by a signal: {err}")),
        }
    });
}

/// The bug the checkpoint target found (2026-12-24, case 3 248 of seed 20): burn's
/// optimizer-record decoder panicked ("Optimizer record tensors should carry a parameter id")
/// on this mutated CartPole checkpoint (tests/golden/fuzz/, the input as the target saved it,
/// signed here as the target signs it). Loading it is an error now, never a panic.
#[test]
fn a_mutated_optimizer_record_is_an_error_not_a_panic() {
    let input =
        std::fs::read(Path::new(ROOT).join("tests/golden/fuzz/checkpoint-optimizer-record.bin"))
            .unwrap();
    let b = signed(input);
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        Trainer::from_checkpoint(&b, CommandSender::default(), EventQueue::new(8))
            .err()
            .map(|e| e.to_string())
    }));
    let e = outcome
        .expect("loading a malformed checkpoint panicked")
        .expect("refused");
    assert!(e.contains("optimizer state"), "{e}");
}
