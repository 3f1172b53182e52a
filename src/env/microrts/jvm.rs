//! The one JVM of the process, started on first use with the engine's jars on its class path.

use crate::env::EnvError;
use jni::{InitArgsBuilder, JNIVersion, JavaVM};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Debian's `openjdk-17-jre-headless`, used when `JAVA_HOME` is not set.
const DEBIAN_JAVA_HOME: &str = "/usr/lib/jvm/java-17-openjdk-amd64";

/// `$JAVA_HOME`, else Debian's OpenJDK 17.
pub fn java_home() -> PathBuf {
    std::env::var_os("JAVA_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(DEBIAN_JAVA_HOME))
}

/// The engine folder: `$PGAE_MICRORTS_DIR`, else `vendor/microrts` in the working directory,
/// else the source tree's `vendor/microrts` (where `scripts/fetch-microrts.sh` puts it).
pub fn default_root() -> PathBuf {
    if let Some(d) = std::env::var_os("PGAE_MICRORTS_DIR").filter(|v| !v.is_empty()) {
        return PathBuf::from(d);
    }
    let here = PathBuf::from("vendor/microrts");
    if here.join("microrts.jar").is_file() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("vendor/microrts")
}

struct Started {
    jvm: JavaVM,
    root: PathBuf,
}

static JVM: OnceLock<Started> = OnceLock::new();
static START: Mutex<()> = Mutex::new(());

fn err(reason: String) -> EnvError {
    EnvError::Backend {
        env: "microRTS".into(),
        reason,
    }
}

/// The JVM with `root`'s jars on its class path (started on the first call; a later call with
/// another engine folder is refused: one JVM per process, one class path).
pub(super) fn jvm(root: &Path) -> Result<&'static JavaVM, EnvError> {
    let root = std::path::absolute(root).unwrap_or_else(|_| root.to_path_buf());
    let _guard = START.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(s) = JVM.get() {
        if s.root != root {
            return Err(err(format!(
                "the JVM of this process runs the engine in {}; a second engine folder ({}) needs another process",
                s.root.display(),
                root.display()
            )));
        }
        return Ok(&s.jvm);
    }
    let jar = root.join("microrts.jar");
    if !jar.is_file() {
        return Err(err(format!(
            "no microRTS engine at {}: run `bash scripts/fetch-microrts.sh` (or set PGAE_MICRORTS_DIR)",
            jar.display()
        )));
    }
    let home = java_home();
    let libjvm = home.join("lib/server/libjvm.so");
    if !libjvm.is_file() {
        return Err(err(format!(
            "no JVM at {} (JAVA_HOME={}): install Debian's openjdk-17-jre-headless \
             (`bash scripts/setup-test-deps.sh`) or set JAVA_HOME to a Java 11+ installation",
            libjvm.display(),
            home.display()
        )));
    }
    let mut cp = vec![jar];
    if let Ok(rd) = std::fs::read_dir(root.join("lib/bots")) {
        let mut bots: Vec<PathBuf> = rd
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "jar"))
            .collect();
        bots.sort();
        cp.extend(bots);
    }
    let cp = std::env::join_paths(&cp)
        .map_err(|e| err(format!("class path: {e}")))?
        .to_string_lossy()
        .into_owned();
    let args = InitArgsBuilder::new()
        .version(JNIVersion::V1_8)
        .option(format!("-Djava.class.path={cp}"))
        .option("-Djava.awt.headless=true")
        // The JVM's signal handlers would take SIGINT from the trainer's Ctrl-C handling.
        .option("-Xrs")
        .build()
        .map_err(|e| err(format!("JVM options: {e}")))?;
    let jvm = JavaVM::with_libjvm(args, || Ok(libjvm.clone()))
        .map_err(|e| err(format!("starting the JVM from {}: {e}", libjvm.display())))?;
    let _ = JVM.set(Started { jvm, root });
    Ok(&JVM.get().expect("just set").jvm)
}
