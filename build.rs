//! With the `mujoco` feature: check that scripts/fetch-mujoco.sh has run and put the MuJoCo
//! library folder into the rpath of every binary, test and example.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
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
