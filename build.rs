//! 1. `configs/*.toml` (tuned hyperparameters per environment) become one JSON object in
//!    `$OUT_DIR/env_configs.json`, so the library reads them with serde_json, which it has
//!    anyway, instead of carrying a TOML parser into the browser build (0.2 MB of wasm).
//! 2. With the `mujoco` feature: check that scripts/fetch-mujoco.sh has run and put the MuJoCo
//!    library folder into the rpath of every binary, test and example.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    env_configs();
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

fn env_configs() {
    println!("cargo::rerun-if-changed=configs");
    let mut all = serde_json::Map::new();
    let mut files: Vec<_> = std::fs::read_dir("configs")
        .expect("configs/ holds the per-environment hyperparameters")
        .map(|e| e.expect("configs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for path in files {
        println!("cargo::rerun-if-changed={}", path.display());
        let id = path.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&path).expect("readable config");
        let table: toml::Table =
            toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        all.insert(id, serde_json::to_value(table).expect("TOML as JSON"));
    }
    let out = std::path::Path::new(&std::env::var("OUT_DIR").unwrap()).join("env_configs.json");
    std::fs::write(out, serde_json::Value::Object(all).to_string()).expect("writing OUT_DIR");
}
