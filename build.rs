//! 1. `configs/*.toml` (tuned hyperparameters per environment) become one JSON object in
//!    `$OUT_DIR/env_configs.json`, so the library reads them with serde_json, which it has
//!    anyway, instead of carrying a TOML parser into the browser build (0.2 MB of wasm).
//!    `configs/presets/*.toml` (the named presets) likewise become `$OUT_DIR/presets.json`, a
//!    preset's `base = "<preset>"` resolved here (its fields over the base's).
//! 2. The commit the binary is built from (`git describe --always`, or `unknown`
//!    outside a git checkout) as `PGAE_BUILD`, which every run's `summary.json` records.
//! 3. With the `mujoco` feature: check that scripts/fetch-mujoco.sh has run and put the MuJoCo
//!    library folder into the rpath of every binary, test and example.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    env_configs();
    build_commit();
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").unwrap_or_default();
    let lib = std::path::Path::new(&dir).join("libmujoco.so");
    if dir.is_empty() || !lib.exists() {
        println!(
            "cargo::error=the `mujoco` feature needs MuJoCo 3.17.0 in vendor/mujoco: run `bash scripts/fetch-mujoco.sh` (looked for {})",
            lib.display()
        );
        return;
    }
    println!("cargo::rerun-if-changed={}", lib.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
}

/// `PGAE_BUILD`: the checkout's commit. Rebuilt when HEAD moves (a commit, a checkout), not
/// when the index changes: a binary built from uncommitted changes says the commit they sit
/// on (`git describe` without `--dirty`, so that `git add` does not recompile the crate).
fn build_commit() {
    let head = std::path::Path::new(".git/HEAD");
    if head.exists() {
        println!("cargo::rerun-if-changed=.git/HEAD");
        let text = std::fs::read_to_string(head).unwrap_or_default();
        if let Some(r) = text.trim().strip_prefix("ref: ") {
            for f in [format!(".git/{r}"), ".git/packed-refs".to_string()] {
                if std::path::Path::new(&f).exists() {
                    println!("cargo::rerun-if-changed={f}");
                }
            }
        }
    }
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--abbrev=10"])
        .output();
    let commit = match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        _ => "unknown".to_string(),
    };
    println!("cargo::rustc-env=PGAE_BUILD={commit}");
}

/// The `*.toml` files of `dir`, by file stem, as TOML tables.
fn tables(dir: &str) -> Vec<(String, toml::Table)> {
    println!("cargo::rerun-if-changed={dir}");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{dir}/: {e}"))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            println!("cargo::rerun-if-changed={}", path.display());
            let id = path.file_stem().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read_to_string(&path).expect("readable config");
            let table = toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (id, table)
        })
        .collect()
}

fn write_json(name: &str, all: serde_json::Map<String, serde_json::Value>) {
    let out = std::path::Path::new(&std::env::var("OUT_DIR").unwrap()).join(name);
    std::fs::write(out, serde_json::Value::Object(all).to_string()).expect("writing OUT_DIR");
}

fn env_configs() {
    let to_json = |t: toml::Table| serde_json::to_value(t).expect("TOML as JSON");
    let envs = tables("configs")
        .into_iter()
        .map(|(id, t)| (id, to_json(t)));
    write_json("env_configs.json", envs.collect());
    let presets = tables("configs/presets");
    let mut all = serde_json::Map::new();
    for (name, table) in &presets {
        let mut fields = toml::Table::new();
        if let Some(base) = table.get("base") {
            let base = base.as_str().expect("`base` names a preset");
            let (_, b) = presets
                .iter()
                .find(|(n, _)| n == base)
                .unwrap_or_else(|| panic!("configs/presets/{name}.toml: no preset `{base}`"));
            assert!(
                !b.contains_key("base"),
                "configs/presets/{base}.toml: one level of `base`"
            );
            fields.extend(b.clone());
        }
        fields.extend(table.clone().into_iter().filter(|(k, _)| k != "base"));
        all.insert(name.clone(), to_json(fields));
    }
    write_json("presets.json", all);
}
