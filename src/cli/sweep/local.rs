//! The local backend: child processes (`pgae sweep run-one`), `--jobs` at a time.

use super::{RunState, SweepArgs, run_state, status};
use crate::cli::run_dir::RunDir;
use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use pgae::sweep::{Cell, Grid};
use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Child processes, `--jobs` at a time, each `pgae sweep run-one`.
pub(super) fn run(args: &SweepArgs, out: &Path, grid: &Grid) -> Result<()> {
    let jobs = args.jobs.unwrap_or_else(cores).max(1);
    let todo: Vec<&Cell> = grid
        .cells
        .iter()
        .filter(|c| run_state(&RunDir::new(out.join(&c.name))) != RunState::Done)
        .collect();
    outln!(
        "{} runs, {} done already, {} to run, {jobs} at a time",
        grid.cells.len(),
        grid.cells.len() - todo.len(),
        todo.len()
    );
    let exe = std::env::current_exe().context("locating the pgae binary")?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let flag = stop.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    let multi = MultiProgress::new();
    let total_steps: u64 = todo.iter().map(|c| c.config.total_steps as u64).sum();
    let overall = multi.add(ProgressBar::new(total_steps.max(1)));
    overall.set_style(
        ProgressStyle::with_template(
            "sweep {elapsed_precise} [{bar:30}] {percent:>3}%  ETA {eta_precise}  {msg}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    // Without a terminal (a log file, CI) the bars are hidden and so is `multi.println`: each
    // run's start, end and failure is then a plain line of its own.
    let plain = multi.is_hidden();
    let say = |line: String| -> Result<()> {
        if plain {
            outln!("{line}");
        } else {
            multi.println(line)?;
        }
        Ok(())
    };
    let n_todo = todo.len();
    let mut started = 0usize;
    struct Job {
        child: Child,
        bar: ProgressBar,
        started: std::time::Instant,
        name: String,
        reader: std::thread::JoinHandle<()>,
        progress: Arc<std::sync::Mutex<u64>>,
    }
    let mut queue = todo.into_iter();
    let mut running: Vec<Job> = vec![];
    let (mut ok, mut failed) = (0usize, Vec::new());
    let mut finished_steps = 0u64;
    let mut forwarded = false;
    loop {
        // A Ctrl-C in a terminal reaches the children too; a signal sent to this process
        // alone (`kill -INT PID`, a scheduler) is passed on, so each job checkpoints and exits.
        if stop.load(Ordering::SeqCst) && !forwarded {
            forwarded = true;
            for j in &running {
                let _ = Command::new("kill")
                    .args(["-INT", &j.child.id().to_string()])
                    .status();
            }
        }
        while running.len() < jobs && !stop.load(Ordering::SeqCst) {
            let Some(cell) = queue.next() else { break };
            let mut child = Command::new(&exe)
                .args(["sweep", "run-one"])
                .arg(out)
                .args(["--index", &cell.index.to_string()])
                .env("RUST_LOG", "warn")
                // One core per job: burn's CPU backend spreads a big op over rayon's pool, and
                // `jobs` pools of `cores` threads each on `cores` cores spin against each other
                // (seen: 4 gridnet runs on 2 cores had not finished a first iteration after 17 min). A caller's
                // own RAYON_NUM_THREADS wins.
                .env(
                    "RAYON_NUM_THREADS",
                    std::env::var("RAYON_NUM_THREADS")
                        .unwrap_or_else(|_| (cores() / jobs).max(1).to_string()),
                )
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .with_context(|| format!("starting {}", exe.display()))?;
            let bar = multi.add(ProgressBar::new(cell.config.total_steps as u64));
            bar.set_style(
                ProgressStyle::with_template("  {prefix:<40} [{bar:20}] {pos}/{len}  {msg}")
                    .unwrap()
                    .progress_chars("=> "),
            );
            bar.set_prefix(cell.name.clone());
            started += 1;
            if plain {
                say(format!("started {} ({started} of {n_todo})", cell.name))?;
            }
            let progress = Arc::new(std::sync::Mutex::new(0u64));
            let stdout = child.stdout.take().expect("piped");
            let (b, p) = (bar.clone(), progress.clone());
            let reader = std::thread::spawn(move || {
                for line in std::io::BufReader::new(stdout)
                    .lines()
                    .map_while(Result::ok)
                {
                    let parts: Vec<&str> = line.split_whitespace().collect();
                    if parts.len() == 4 && parts[0] == "progress" {
                        if let Ok(s) = parts[1].parse::<u64>() {
                            b.set_position(s);
                            *p.lock().unwrap() = s;
                        }
                        b.set_message(format!("return {}", parts[3]));
                    }
                }
            });
            running.push(Job {
                child,
                bar,
                started: std::time::Instant::now(),
                name: cell.name.clone(),
                reader,
                progress,
            });
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            if let Some(status) = running[i].child.try_wait()? {
                let job = running.swap_remove(i);
                let _ = job.reader.join();
                finished_steps += *job.progress.lock().unwrap();
                job.bar.finish_and_clear();
                let took = job.started.elapsed().as_secs_f64();
                if status.success() {
                    ok += 1;
                    if plain {
                        say(format!(
                            "done {} in {:.0} s ({ok} of {n_todo} done, {} failed)",
                            job.name,
                            took,
                            failed.len()
                        ))?;
                    }
                } else {
                    let why = std::fs::read_to_string(out.join(&job.name).join("error.txt"))
                        .unwrap_or_else(|_| format!("exit status {status}"));
                    say(format!("failed: {} ({})", job.name, why.trim()))?;
                    failed.push(job.name);
                }
            } else {
                i += 1;
            }
        }
        let live: u64 = running.iter().map(|j| *j.progress.lock().unwrap()).sum();
        overall.set_position(finished_steps + live);
        overall.set_message(format!(
            "{ok} done, {} failed, {} running",
            failed.len(),
            running.len()
        ));
    }
    overall.finish();
    if stop.load(Ordering::SeqCst) {
        eprintln!(
            "interrupted: the running jobs checkpointed; run the same command again to continue"
        );
    }
    let (done, nfailed, other) = status(out)?;
    if nfailed > 0 || other > 0 {
        bail!(
            "{nfailed} runs failed and {other} did not finish (see `pgae sweep status {}`)",
            out.display()
        );
    }
    outln!("all {done} runs done");
    Ok(())
}
