//! One writer per folder: `pgae sweep` holds its sweep folder, `pgae train` its run folder,
//! through a `.lock` file that names the holder (host, pid, the process's start time, since
//! when, the command).
//!
//! The file is written whole to a temporary name and hard-linked to `.lock`, so a reader never
//! sees half a lock and two writers cannot both win. A lock is stale, and taken over with a
//! line that says so, when its holder is gone: on this host and this boot, no process with
//! that pid, or one that started at another time (the pid was reused); on this host but an
//! earlier boot, always. A lock held on another host (a shared file system) is never guessed
//! stale: the message says how to remove it once that process is known to be gone.
//!
//! Beside it, a sweep's run folder has a second, different sign of life: the `.running`
//! heartbeat that `pgae sweep run-one` touches every few seconds (`cli/sweep`). The two answer
//! different questions and are kept apart on purpose: `.lock` is exact but only on its own host
//! (it never expires, so a run is never trained twice at once), the heartbeat is approximate but
//! works from any host (a Slurm array's runs on other nodes: it goes stale on its own when
//! a node dies, so the sweep can start the run again). Both use [`hostname`] and
//! [`process_alive`] for the same-host case.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The lock's file name inside the folder it guards.
pub const LOCK_FILE: &str = ".lock";

/// Who holds a lock, as its file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    pub host: String,
    pub boot: String,
    pub pid: u32,
    /// The process's start time in clock ticks after boot (`/proc/PID/stat`, field 22).
    pub start: u64,
    /// Seconds since 1970 when the lock was taken.
    pub since: u64,
    pub command: String,
}

impl Holder {
    /// This process.
    fn me(command: &str) -> Holder {
        let pid = std::process::id();
        Holder {
            host: hostname(),
            boot: boot_id(),
            pid,
            start: start_ticks(pid).unwrap_or(0),
            since: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            command: command.to_string(),
        }
    }

    fn to_text(&self) -> String {
        format!(
            "host={}\nboot={}\npid={}\nstart={}\nsince={}\ncommand={}\n",
            self.host, self.boot, self.pid, self.start, self.since, self.command
        )
    }

    fn parse(text: &str) -> Option<Holder> {
        let get = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(k)?.strip_prefix('='))
                .map(str::to_string)
        };
        Some(Holder {
            host: get("host")?,
            boot: get("boot")?,
            pid: get("pid")?.parse().ok()?,
            start: get("start")?.parse().ok()?,
            since: get("since")?.parse().ok()?,
            command: get("command").unwrap_or_default(),
        })
    }

    /// Whether the holder is certainly gone (see the module's documentation).
    fn is_gone(&self) -> bool {
        if self.host != hostname() {
            return false;
        }
        if self.boot != boot_id() {
            return true;
        }
        match start_ticks(self.pid) {
            None => true,
            Some(t) => t != self.start,
        }
    }

    /// "process 123 on host since 2026-12-24 02:31:07 UTC (`pgae sweep …`)".
    pub fn describe(&self) -> String {
        format!(
            "process {} on {} since {} ({})",
            self.pid,
            self.host,
            utc(self.since),
            self.command
        )
    }
}

/// A held lock: removed when dropped (a killed process leaves it behind, and the next one
/// finds it stale).
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    me: Holder,
}

impl FolderLock {
    /// Takes `dir`'s lock for `command`, taking over a stale one; a live holder is an error
    /// that names it and says what to do. `dir` must exist.
    pub fn acquire(dir: &Path, command: &str) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let me = Holder::me(command);
        for _ in 0..3 {
            let tmp = dir.join(format!("{LOCK_FILE}.{}.tmp", me.pid));
            std::fs::write(&tmp, me.to_text())
                .with_context(|| format!("writing {}", tmp.display()))?;
            let linked = std::fs::hard_link(&tmp, &path);
            let _ = std::fs::remove_file(&tmp);
            match linked {
                Ok(()) => return Ok(FolderLock { path, me }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
            match read_holder(&path) {
                // Removed between the link and the read: try again.
                Err(_) if !path.exists() => continue,
                Ok(h) if !h.is_gone() => bail!(
                    "{} is in use by {}: wait for it to finish or stop it (Ctrl-C, or `kill {}`; \
                     it checkpoints and exits), then run this again{}",
                    dir.display(),
                    h.describe(),
                    h.pid,
                    if h.host == hostname() {
                        String::new()
                    } else {
                        format!(
                            ". It runs on another host: if you know it is gone, remove {}",
                            path.display()
                        )
                    }
                ),
                Ok(h) => {
                    eprintln!(
                        "{}: taking over the lock left by {}, which is gone",
                        dir.display(),
                        h.describe()
                    );
                }
                // Not a lock pgae wrote whole (the link makes a half-written one impossible):
                // an edited or foreign file. Refuse rather than guess.
                Err(why) => bail!(
                    "{} holds a {LOCK_FILE} that pgae cannot read ({why}): if no pgae process \
                     uses this folder, remove {} and run this again",
                    dir.display(),
                    path.display()
                ),
            }
            std::fs::remove_file(&path)
                .with_context(|| format!("removing the stale {}", path.display()))?;
        }
        bail!(
            "{}: could not take its {LOCK_FILE} (another process keeps taking it)",
            dir.display()
        )
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Only our own lock (a process that took over a lock we left as stale is not ours
        // to remove).
        if read_holder(&self.path).is_ok_and(|h| h == self.me) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The holder of `dir`'s lock if a live process holds it (for a check that takes no lock).
pub fn live_holder(dir: &Path) -> Option<Holder> {
    read_holder(&dir.join(LOCK_FILE))
        .ok()
        .filter(|h| !h.is_gone() && h.pid != std::process::id())
}

fn read_holder(path: &Path) -> Result<Holder, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    Holder::parse(&text).ok_or_else(|| "not a pgae lock file".to_string())
}

pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "localhost".into())
}

fn boot_id() -> String {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id")
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// Field 22 of `/proc/PID/stat` (after the parenthesised command name, which may hold spaces)
/// of a live process: `None` when there is none, or only its zombie (a killed process whose
/// parent died too stays a zombie where nothing reaps orphans, as in some containers).
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace();
    // `rest` starts at field 3 (state): field 22 is its 20th.
    if matches!(fields.next(), Some("Z" | "X" | "x")) {
        return None;
    }
    fields.nth(18)?.parse().ok()
}

/// Whether a process with this pid runs on this host (a zombie does not).
pub fn process_alive(pid: u32) -> bool {
    start_ticks(pid).is_some()
}

/// `YYYY-MM-DD HH:MM:SS UTC` from seconds since 1970 (civil-from-days, H. Hinnant).
fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_matches_known_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        // As `date -u -d @SECONDS` prints them.
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_798_086_667), "2026-12-24 04:31:07 UTC");
    }

    #[test]
    fn a_zombie_is_not_alive() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        // Not reaped yet: a zombie until wait().
        let t0 = std::time::Instant::now();
        while process_alive(pid) {
            assert!(t0.elapsed().as_secs() < 10, "`true` did not exit");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(
            std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "a zombie"
        );
        child.wait().unwrap();
        assert!(process_alive(std::process::id()));
    }

    #[test]
    fn a_live_lock_refuses_a_dead_one_is_taken_over() {
        let dir = std::env::temp_dir().join(format!("pgae-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // A live holder: a child process that sleeps.
        let mut child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let mut other = Holder::me("pgae sweep other");
        other.pid = child.id();
        other.start = start_ticks(child.id()).unwrap();
        std::fs::write(dir.join(LOCK_FILE), other.to_text()).unwrap();
        let err = FolderLock::acquire(&dir, "pgae sweep mine")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("process {} on {}", child.id(), hostname()))
                && err.contains("pgae sweep other")
                && err.contains("run this again"),
            "{err}"
        );
        // The same pid with another start time: reused, so the lock is stale.
        let mut reused = other.clone();
        reused.start += 1;
        std::fs::write(dir.join(LOCK_FILE), reused.to_text()).unwrap();
        let lock = FolderLock::acquire(&dir, "pgae sweep mine").unwrap();
        assert_eq!(live_holder(&dir), None, "our own lock is not another's");
        drop(lock);
        assert!(!dir.join(LOCK_FILE).exists(), "released on drop");
        // The holder killed: stale.
        std::fs::write(dir.join(LOCK_FILE), other.to_text()).unwrap();
        assert_eq!(live_holder(&dir), Some(other.clone()));
        child.kill().unwrap();
        child.wait().unwrap();
        assert_eq!(live_holder(&dir), None);
        let lock = FolderLock::acquire(&dir, "pgae sweep mine").unwrap();
        // Held: a second taker in this process is refused too (its pid is alive).
        assert!(FolderLock::acquire(&dir, "again").is_err());
        drop(lock);
        // Another host: never guessed stale.
        let mut remote = other;
        remote.host = "elsewhere".into();
        std::fs::write(dir.join(LOCK_FILE), remote.to_text()).unwrap();
        let err = FolderLock::acquire(&dir, "x").unwrap_err().to_string();
        assert!(
            err.contains("another host") && err.contains("remove"),
            "{err}"
        );
        // Not a lock: refused, with the fix.
        std::fs::write(dir.join(LOCK_FILE), "garbage").unwrap();
        let err = FolderLock::acquire(&dir, "x").unwrap_err().to_string();
        assert!(err.contains("cannot read"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
