//! The Slurm backend: one job array over the runs that are not done, waited for with squeue.

use super::{RunState, SweepArgs, run_state, status};
use crate::cli::run_dir::RunDir;
use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use pgae::sweep::Grid;
use pgae::trainer::write_atomic;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// One Slurm job array over the runs that are not done.
pub(super) fn run(args: &SweepArgs, out: &Path, grid: &Grid) -> Result<()> {
    let out = std::fs::canonicalize(out)?;
    let todo: Vec<usize> = grid
        .cells
        .iter()
        .filter(|c| run_state(&RunDir::new(out.join(&c.name))) != RunState::Done)
        .map(|c| c.index)
        .collect();
    if todo.is_empty() {
        outln!("all {} runs are done", grid.cells.len());
        return Ok(());
    }
    let exe = std::fs::canonicalize(std::env::current_exe()?)?;
    let logs = out.join("slurm");
    std::fs::create_dir_all(&logs)?;
    let mut array = compress_ranges(&todo);
    if let Some(k) = args.max_parallel {
        array.push_str(&format!("%{k}"));
    }
    let mut script = String::from("#!/bin/bash\n");
    script.push_str("#SBATCH --job-name=pgae-sweep\n");
    script.push_str(&format!("#SBATCH --array={array}\n"));
    script.push_str(&format!("#SBATCH --output={}/%A_%a.out\n", logs.display()));
    script.push_str(&format!("#SBATCH --cpus-per-task={}\n", args.cpus_per_task));
    if let Some(p) = &args.partition {
        script.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &args.time {
        script.push_str(&format!("#SBATCH --time={t}\n"));
    }
    script.push_str(&format!(
        "# The sweep folder must be on a filesystem every node sees.\nexec {} sweep run-one {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        shell_quote(&exe.display().to_string()),
        shell_quote(&out.display().to_string())
    ));
    let path = logs.join("sweep.sbatch");
    write_atomic(&path, script.as_bytes())?;
    let cmd = format!("sbatch --parsable {}", path.display());
    if args.dry_run {
        outln!("{script}");
        outln!("dry run: would submit {} runs with `{cmd}`", todo.len());
        return Ok(());
    }
    let sub = Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .map_err(|e| {
            anyhow::anyhow!(
                "cannot run sbatch ({e}): install Slurm's client tools (Debian: slurm-client) and \
                 point SLURM_CONF at the cluster, or use --backend local"
            )
        })?;
    if !sub.status.success() {
        bail!(
            "sbatch refused the array: {}",
            String::from_utf8_lossy(&sub.stderr).trim()
        );
    }
    let job = String::from_utf8_lossy(&sub.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or("")
        .to_string();
    outln!(
        "submitted job array {job} ({} runs; logs in {})",
        todo.len(),
        logs.display()
    );
    if args.no_wait {
        outln!(
            "not waiting: `pgae sweep status {}` tells where the runs stand",
            out.display()
        );
        return Ok(());
    }
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("slurm {elapsed_precise} [{bar:30}] {pos}/{len} runs ended")
            .unwrap()
            .progress_chars("=> "),
    );
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-j", &job, "-o", "%i"])
            .output();
        let queued = match q {
            Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).lines().count(),
            // The job left squeue's memory: nothing of it is queued.
            Ok(_) => 0,
            Err(e) => bail!("cannot run squeue ({e}): is Slurm's client installed?"),
        };
        bar.set_position(todo.len().saturating_sub(queued) as u64);
        if queued == 0 {
            break;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    bar.finish();
    let (done, failed, other) = status(&out)?;
    if failed > 0 || other > 0 {
        bail!("{failed} runs failed and {other} did not finish");
    }
    outln!("all {done} runs done");
    Ok(())
}

/// `[0,1,2,5,7,8]` → `0-2,5,7-8`.
fn compress_ranges(v: &[usize]) -> String {
    let mut parts = vec![];
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ranges_compress() {
        assert_eq!(super::compress_ranges(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(super::compress_ranges(&[3]), "3");
    }
}
