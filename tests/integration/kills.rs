//! Runs killed without warning (SIGKILL) at random moments and resumed each time end exactly
//! where an uninterrupted run with the same seed ends: the same metrics.csv rows (time columns
//! aside), the same summary.json (times aside), and a checkpoint with the same saved trainer
//! state (times aside), the same networks (the critic's values on fixed observations, bit for
//! bit) and the same Adam state (two more updates from each give the same numbers).
//!
//! The moments are uniform over the run's measured length, so they fall in collection, the
//! update, the checkpoint write and the metrics append in proportion to the time each takes
//! (`--checkpoint-every 1` makes the writes frequent), and in start-up and checkpoint loading
//! when short. The random numbers come from a fixed seed printed with the counts; a failing
//! case names the kill it followed.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pgae::events::Event;
use pgae::ppo::PpoOverrides;
use pgae::trainer::{CommandSender, EventQueue, Status, Trainer};

// The kill moments, reproducible from the seed.
use crate::common::SplitMix as Moments;
use crate::common::{stderr_of, text};

fn tempdir(name: &str) -> PathBuf {
    let d =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("kills-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The metrics columns that time the run: they differ between any two runs.
const TIME_COLUMNS: [&str; 6] = ["wall_s", "sps", "env_s", "inference_s", "gae_s", "update_s"];

/// metrics.csv without its time columns, a row a line.
fn timeless_metrics(run: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|i| !TIME_COLUMNS.contains(&header[*i]))
        .collect();
    let pick = |l: &str| {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(
            f.len(),
            header.len(),
            "a metrics row with the wrong width: {l:?}"
        );
        keep.iter().map(|i| f[*i]).collect::<Vec<_>>().join(",")
    };
    std::iter::once(pick(&header.join(",")))
        .chain(lines.map(pick))
        .collect()
}

fn timeless_summary(run: &Path) -> serde_json::Value {
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let o = s.as_object_mut().unwrap();
    for k in ["wall_s", "cpu_s", "sps"] {
        assert!(o.remove(k).is_some(), "summary.json lacks {k}");
    }
    s
}

/// The checkpoint's saved state as JSON with its times removed (the first of its three parts,
/// see `Trainer::checkpoint_bytes`; the other two, the networks' and the optimizer's records,
/// hold burn's random parameter ids, so they are compared by what they do: see
/// [`assert_same_networks`]).
fn timeless_state(run: &Path) -> serde_json::Value {
    let bytes = std::fs::read(run.join("checkpoint.pgae")).unwrap();
    assert_eq!(&bytes[..8], b"PGAECKPT");
    let n = u64::from_le_bytes(bytes[20..28].try_into().unwrap()) as usize;
    let mut json: serde_json::Value = serde_json::from_slice(&bytes[28..28 + n]).unwrap();
    let state = json["state"].as_object_mut().unwrap();
    for k in ["wall_s", "cpu_s", "timings"] {
        state.remove(k);
    }
    json
}

fn load(run: &Path) -> Trainer {
    let bytes = std::fs::read(run.join("checkpoint.pgae")).unwrap();
    Trainer::from_checkpoint(&bytes, CommandSender::default(), EventQueue::new(1 << 16)).unwrap()
}

/// The critic's values on 256 fixed observations, bit for bit.
fn probe_values(t: &Trainer) -> Vec<u32> {
    let d = t.vec_env().obs_dim();
    let mut m = Moments(99);
    let obs: Vec<f32> = (0..256 * d)
        .map(|_| (4.0 * m.next_f64() - 2.0) as f32)
        .collect();
    t.agent().values(&obs).iter().map(|v| v.to_bits()).collect()
}

/// Both checkpoints hold the same networks and the same optimizer state: the critic gives the
/// same values on fixed observations, and two more iterations from each (whose updates read
/// Adam's moments) give the same metrics and the same values again.
fn assert_same_networks(want: &Path, got: &Path, what: &str) {
    let (mut a, mut b) = (load(want), load(got));
    assert!(
        probe_values(&a) == probe_values(&b),
        "{what}: the checkpoint's networks differ"
    );
    let more = a.global_step() as usize + 2 * a.config().num_envs * a.config().horizon;
    let budget = PpoOverrides {
        total_steps: Some(more),
        ..Default::default()
    };
    let mut rows = vec![];
    for t in [&mut a, &mut b] {
        t.set_budgets(&budget).unwrap();
        let events = t.events();
        while t.step_for(Duration::from_millis(20)).unwrap() != Status::Finished {}
        let m: Vec<String> = events
            .drain()
            .into_iter()
            .filter_map(|e| match e {
                Event::Iteration(x) => Some(format!(
                    "{:?}",
                    (
                        x.global_step,
                        x.policy_loss,
                        x.value_loss,
                        x.approx_kl,
                        x.entropy
                    )
                )),
                _ => None,
            })
            .collect();
        rows.push(m);
    }
    assert!(
        !rows[0].is_empty() && rows[0] == rows[1],
        "{what}: the optimizer state differs: {rows:?}"
    );
    assert!(
        probe_values(&a) == probe_values(&b),
        "{what}: the networks differ after two more updates"
    );
}

/// Asserts that two run folders hold the same run, times aside; returns how many metrics
/// rows they share.
fn assert_same_run(want: &Path, got: &Path, what: &str) -> usize {
    let (a, b) = (timeless_metrics(want), timeless_metrics(got));
    if let Some(i) = (0..a.len().max(b.len())).find(|i| a.get(*i) != b.get(*i)) {
        panic!(
            "{what}: metrics.csv differs first at line {} of {} / {}:\n  uninterrupted {:?}\n  killed        {:?}",
            i + 1,
            a.len(),
            b.len(),
            a.get(i),
            b.get(i)
        );
    }
    assert_eq!(
        timeless_summary(want),
        timeless_summary(got),
        "{what}: summary.json"
    );
    assert!(
        timeless_state(want) == timeless_state(got),
        "{what}: the checkpoint's saved state differs"
    );
    assert_same_networks(want, got, what);
    a.len() - 1
}

fn spawn(args: &[String], group: bool) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pgae"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    if group {
        use std::os::unix::process::CommandExt;
        c.process_group(0);
    }
    c.spawn().expect("run pgae")
}

/// SIGKILL to the child and, with `group`, to every process in its group (a sweep's jobs).
fn kill(child: &mut Child, group: bool) {
    if group {
        // SAFETY: a plain kill(2) of the process group the child leads.
        unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
    } else {
        child.kill().unwrap();
    }
    child.wait().unwrap();
}

/// What the kill loop counted.
#[derive(Debug, Default)]
struct Kills {
    /// Kills that found the process running.
    landed: usize,
    /// Starts that had ended on their own before the kill (a short delay after a long wait).
    ended: usize,
}

/// Starts `start(is_first)` again and again, each time killed after a moment drawn uniformly
/// from `[0, span)`, until `kills` kills have landed; then once more to the end.
fn kill_loop(
    kills: usize,
    span: Duration,
    seed: u64,
    group: bool,
    mut start: impl FnMut(usize) -> Vec<String>,
) -> Kills {
    let mut moments = Moments(seed);
    let mut k = Kills::default();
    let mut attempt = 0;
    while k.landed < kills {
        let mut child = spawn(&start(attempt), group);
        let wait = span.mul_f64(moments.next_f64());
        let t0 = Instant::now();
        let mut ended = None;
        while t0.elapsed() < wait {
            if let Some(s) = child.try_wait().unwrap() {
                ended = Some(s);
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        match ended {
            Some(s) => {
                let err = stderr_of(&mut child);
                assert!(
                    s.success(),
                    "attempt {attempt} (after {} kills) failed: {err}",
                    k.landed
                );
                child.wait().unwrap(); // reaped by try_wait already: the same status
                k.ended += 1;
                // Finished: the next start resumes a complete run (nothing to do); go on
                // killing only while the run is not done.
                return k;
            }
            None => {
                kill(&mut child, group);
                k.landed += 1;
            }
        }
        attempt += 1;
        assert!(attempt < 20 * kills, "the kill loop does not end");
    }
    // To the end, uninterrupted.
    let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(start(attempt))
        .output()
        .unwrap();
    assert!(o.status.success(), "the final resume failed: {}", text(&o));
    k
}

/// `pgae train --quiet --sink csv --checkpoint-every 1` and `extra`.
fn train_args(extra: &[&str]) -> Vec<String> {
    [
        "train",
        "--quiet",
        "--sink",
        "csv",
        "--checkpoint-every",
        "1",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .collect()
}

/// Runs `pgae ARGS` to success (else fails with its output) and says how long it took: the
/// uninterrupted run whose length the kills are spread over.
fn run_ok(args: &[String]) -> Duration {
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    t0.elapsed()
}

/// A `pgae train` run killed `kills` times and resumed, against the same run uninterrupted.
fn train_killed(name: &str, args: &[&str], kills: usize, seed: u64) {
    let dir = tempdir(name);
    let (want, got) = (dir.join("uninterrupted"), dir.join("killed"));
    let owned = |out: &Path| -> Vec<String> {
        let mut a = train_args(args);
        a.extend(["--out".to_string(), out.display().to_string()]);
        a
    };
    let length = run_ok(&owned(&want));
    // About half the run's length spread over the kills: the last start finishes the rest.
    let span = length.mul_f64(1.0 / kills as f64);
    let k = kill_loop(kills, span, seed, false, |_| {
        if got.join("checkpoint.pgae").exists() {
            train_args(&["--resume", got.to_str().unwrap()])
        } else {
            owned(&got)
        }
    });
    let rows = assert_same_run(&want, &got, name);
    println!(
        "{name}: {} kills landed at random moments (seed {seed:#x}, within {span:?} of each start; \
         the uninterrupted run took {length:?}), {} starts ended on their own; 0 mismatches \
         over {rows} metrics rows, summary.json and the checkpoint",
        k.landed, k.ended
    );
    assert!(k.landed >= kills);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_cartpole_run_killed_30_times_ends_as_an_uninterrupted_one() {
    train_killed(
        "cartpole",
        &[
            "--env",
            "CartPole-v1",
            "--seed",
            "5",
            "--horizon",
            "64",
            "--partial",
            "24",
            "--total-steps",
            "30000",
        ],
        30,
        0x5EED_0001,
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn a_hopper_run_killed_30_times_ends_as_an_uninterrupted_one() {
    // The authors' preset: NoisyLinear noise, a zero bootstrap, observation normalization.
    train_killed(
        "hopper",
        &[
            "--env",
            "Hopper-v5",
            "--preset",
            "authors",
            "--seed",
            "2",
            "--horizon",
            "64",
            "--partial",
            "32",
            "--total-steps",
            "12000",
        ],
        30,
        0x5EED_0002,
    );
}

#[cfg(feature = "report")]
#[test]
fn a_sweep_with_two_jobs_killed_30_times_ends_as_an_uninterrupted_one() {
    let dir = tempdir("sweep");
    let file = dir.join("grid.toml");
    std::fs::write(
        &file,
        "env = \"CartPole-v1\"\nhorizon = 64\npartial = [16, \"T\"]\nseed = [1, 2]\n\
         total_steps = 20000\n",
    )
    .unwrap();
    let (want, got) = (dir.join("uninterrupted"), dir.join("killed"));
    let args = |out: &Path| -> Vec<String> {
        [
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let length = run_ok(&args(&want));
    let kills = 30;
    let span = length.mul_f64(1.0 / kills as f64);
    let k = kill_loop(kills, span, 0x5EED_0003, true, |_| args(&got));
    let grid: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(want.join("grid.json")).unwrap()).unwrap();
    let cells = grid["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    let mut rows = 0;
    for c in cells {
        let name = c["name"].as_str().unwrap();
        rows += assert_same_run(&want.join(name), &got.join(name), name);
    }
    println!(
        "sweep --jobs 2: {} kills of the whole process group landed (seed 0x5EED0003, within \
         {span:?} of each start; the uninterrupted sweep took {length:?}), {} starts ended on \
         their own; 4 runs, 0 mismatches over {rows} metrics rows, summaries and checkpoints",
        k.landed, k.ended
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Whether this machine lets a test mount a small tmpfs in a mount namespace of its own.
fn can_mount_tmpfs() -> bool {
    Command::new("unshare")
        .args(["-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_full_disk_at_a_random_moment_keeps_the_last_checkpoint_and_the_rows_before_it() {
    if !can_mount_tmpfs() {
        eprintln!("skipped: this machine cannot mount a tmpfs (unshare -rm, mount -t tmpfs)");
        return;
    }
    let dir = tempdir("disk");
    let args = [
        "--env",
        "CartPole-v1",
        "--seed",
        "9",
        "--horizon",
        "64",
        "--partial",
        "32",
        "--total-steps",
        "40000",
    ];
    let train = |out: &str| -> String {
        let mut a = vec![
            env!("CARGO_BIN_EXE_pgae").to_string(),
            "train".into(),
            "--quiet".into(),
            "--sink".into(),
            "csv".into(),
            "--checkpoint-every".into(),
            "2".into(),
        ];
        a.extend(args.iter().map(|s| s.to_string()));
        a.extend(["--out".into(), out.into()]);
        a.join(" ")
    };
    let want = dir.join("uninterrupted");
    let o = Command::new("sh")
        .args(["-c", &train(want.to_str().unwrap())])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // The folder's largest moment: every file, and the checkpoint twice (the new one is
    // written beside the old before it replaces it).
    let size = |f: &str| std::fs::metadata(want.join(f)).map_or(0, |m| m.len());
    let peak = ["metrics.csv", "summary.json", "bias.json", "config.toml"]
        .iter()
        .map(|f| size(f))
        .sum::<u64>()
        + 2 * size("checkpoint.pgae");
    let mut moments = Moments(0x5EED_0004);
    let (mut filled, mut resumed) = (0, 0);
    for trial in 0..8 {
        // tmpfs sizes from 8 KiB to the peak: the disk fills at a random point of the run.
        let kib = 8 + (moments.next_f64() * (peak / 1024) as f64) as u64;
        let mnt = dir.join(format!("mnt{trial}"));
        let kept = dir.join(format!("kept{trial}"));
        std::fs::create_dir_all(&mnt).unwrap();
        let script = format!(
            "mount -t tmpfs -o size={kib}k tmpfs {m} || exit 99; {cmd}; echo $? > {k}.rc; \
             cp -a {m}/run {k}",
            m = mnt.display(),
            k = kept.display(),
            cmd = train(&format!("{}/run", mnt.display())),
        );
        let o = Command::new("unshare")
            .args(["-rm", "sh", "-c", &script])
            .output()
            .unwrap();
        let log = text(&o);
        let rc: i32 = std::fs::read_to_string(dir.join(format!("kept{trial}.rc")))
            .unwrap_or_else(|_| panic!("trial {trial} ({kib} KiB) did not run: {log}"))
            .trim()
            .parse()
            .unwrap();
        if rc == 0 {
            continue; // the run fit
        }
        filled += 1;
        assert!(
            log.contains("No space left on device") && log.contains("intact"),
            "trial {trial} ({kib} KiB): the error does not say what happened: {log}"
        );
        if !kept.join("checkpoint.pgae").exists() {
            continue; // full before the first checkpoint: nothing to keep
        }
        // What was left resumes, on a disk with room, to the uninterrupted run's end.
        let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
            .args([
                "train",
                "--quiet",
                "--sink",
                "csv",
                "--checkpoint-every",
                "2",
            ])
            .args(["--resume", kept.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "trial {trial} ({kib} KiB): the kept run does not resume: {}",
            text(&o)
        );
        assert_same_run(
            &want,
            &kept,
            &format!("full disk, trial {trial} ({kib} KiB)"),
        );
        resumed += 1;
    }
    println!(
        "full disk: 8 tmpfs sizes drawn from 8 KiB to {} KiB (seed 0x5EED0004): {filled} \
         filled during the run, {resumed} of them left a checkpoint that resumed to the \
         uninterrupted run's end, 0 mismatches",
        peak / 1024 + 8
    );
    assert!(filled > 0, "no trial filled the disk");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Waits until `path` exists (the first process has started and holds its folder).
fn wait_for(path: &Path, child: &mut Child) {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the first process ended before {} appeared",
            path.display()
        );
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(feature = "report")]
#[test]
fn a_second_writer_is_refused_naming_the_first_and_a_dead_ones_lock_is_taken_over() {
    let dir = tempdir("writers");
    let file = dir.join("grid.toml");
    std::fs::write(
        &file,
        "env = \"CartPole-v1\"\nhorizon = 64\nseed = [1, 2]\ntotal_steps = 400000\n",
    )
    .unwrap();
    let out = dir.join("sweep");
    let sweep: Vec<String> = [
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    // Two sweeps on one folder: the second is refused at once, naming the first.
    let mut first = spawn(&sweep, true);
    wait_for(&out.join(".lock"), &mut first);
    let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(&sweep)
        .output()
        .unwrap();
    let log = text(&o);
    assert!(!o.status.success(), "{log}");
    assert!(
        log.contains(&format!("is in use by process {} on ", first.id()))
            && log.contains(" since ")
            && log.contains("pgae sweep"),
        "{log}"
    );
    // The first killed without warning: its lock is stale and the next sweep takes it over.
    kill(&mut first, true);
    let mut again = spawn(&sweep, true);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) && again.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(10));
    }
    kill(&mut again, true);
    let err = stderr_of(&mut again);
    assert!(
        err.contains("taking over the lock left by process") && err.contains("which is gone"),
        "{err}"
    );

    // Two `pgae train` on one run folder: the same.
    let run = dir.join("run");
    let mut first = spawn(
        &train_args(&["--total-steps", "400000", "--out", run.to_str().unwrap()]),
        false,
    );
    wait_for(&run.join("checkpoint.pgae"), &mut first);
    let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(train_args(&["--resume", run.to_str().unwrap()]))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o).contains(&format!("is in use by process {} on ", first.id())),
        "{}",
        text(&o)
    );
    kill(&mut first, false);
    let o = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(train_args(&[
            "--resume",
            run.to_str().unwrap(),
            "--total-steps",
            "3000",
        ]))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("taking over the lock"), "{}", text(&o));
    assert!(!run.join(".lock").exists(), "released at the end");
    println!("two writers: 2 refused at once naming the holder, 2 stale locks taken over");
    let _ = std::fs::remove_dir_all(&dir);
}
