//! Sweep files: lists of values whose product is a grid of runs (`pgae sweep`).
//!
//! ```toml
//! env = ["Hopper-v5", "Walker2d-v5"]
//! preset = "cleanrl"            # one value, or a list
//! horizon = [256, 512]
//! partial = [128, 256, "T", "auto"]   # "T": ε = T (plain PPO); pairs with ε > T are skipped
//! seed = [1, 2, 3]
//! total_steps = 200_000
//! learning_rate = [3e-4, 1e-4]  # any PpoConfig field, as a scalar or a list
//!
//! # Optional named variants (an ablation): each is a set of fields over the preset, and
//! # multiplies the grid like a preset list; its name prefixes the cell's.
//! [variant.base]                # no change
//! [variant.epochs2]
//! update_epochs = 2
//!
//! # Optional: the order the runs go in. "grid" (the default): the last key varies fastest, so
//! # each arm's seeds run one after another; "seed": each seed's runs go together (seed 1 of
//! # every arm, then seed 2, …), so a study stopped halfway holds complete seed-matched pairs.
//! order = "seed"
//!
//! # Optional: the environment's keyword arguments for every run (`--env-arg KEY=VALUE`).
//! [env_args]
//! max_steps = 1000
//! ```
//!
//! A second stage of a curriculum starts each run from the same-named run of a first sweep
//! (`--init-from`; `{run}` is the cell's name without its env, `{env}` and `{seed}` its own):
//!
//! ```toml
//! init_from = "results/stage1/MicroRTS-basesWorkers8x8-vs-RandomBiasedAI/{run}"
//! ```
//!
//! Each cell of the grid gets a stable, readable name, e.g. `Hopper-v5/horizon512-partial256/seed3`
//! (fields given as lists of more than one value add `-field<value>`), and a fully resolved
//! [`PpoConfig`] (env defaults or preset, then the cell's fields, validated).

use crate::gae::PartialRule;
use crate::ppo::{PpoConfig, PpoOverrides, Preset};
use serde::{Deserialize, Serialize};

mod file;
mod study;

use file::{
    check_keys, combos, env_args, env_ids, field_names, fill_init_from, grid_lists, init_from,
    presets, seed_order, text, variants,
};
pub use study::{Correction, Interaction, Study, StudyMetric, StudyTest};

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub index: usize,
    /// Relative folder of the run in the sweep folder.
    pub name: String,
    pub env: String,
    pub preset: Option<Preset>,
    /// The values of this cell's grid keys, by key (`horizon`, `partial`, `seed`, …), as text.
    pub values: Vec<(String, String)>,
    pub config: PpoConfig,
    /// The environment's keyword arguments (the sweep file's `[env_args]` table).
    #[serde(default, skip_serializing_if = "crate::env::EnvArgs::is_empty")]
    pub env_args: crate::env::EnvArgs,
    /// The run whose trained policy this one starts from (the sweep file's `init_from`, its
    /// placeholders filled in), as written there: relative paths are the caller's to resolve.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<String>,
}

/// A grid: its cells and the combinations left out (ε > T).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub cells: Vec<Cell>,
    pub skipped: Vec<String>,
    /// The question the sweep was declared to answer (`[study]`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<Study>,
}

/// The name a cell had before run folders spelled out their fields (`T512-e256` for
/// `horizon512-partial256`, kept wherever it stands in the path), or `None` where nothing in the
/// name changed. `pgae sweep` resumes a sweep folder made under the old names with them, and an
/// `init_from` finds a first stage run under them.
pub fn legacy_name(name: &str) -> Option<String> {
    let seg = |s: &str| -> String {
        let mut toks: Vec<String> = s.split('-').map(str::to_string).collect();
        for i in 0..toks.len().saturating_sub(1) {
            let h = toks[i]
                .strip_prefix("horizon")
                .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
            if let (Some(h), Some(p)) = (h, toks[i + 1].strip_prefix("partial")) {
                let (h, p) = (format!("T{h}"), format!("e{p}"));
                toks[i] = h;
                toks[i + 1] = p;
            }
        }
        toks.join("-")
    };
    let old: Vec<String> = name.split('/').map(seg).collect();
    let old = old.join("/");
    (old != name).then_some(old)
}

/// Parses a sweep file and expands its grid. Every error names the key and the fix.
pub fn expand(text_in: &str) -> Result<Grid, String> {
    let table: toml::Table = toml::from_str(text_in).map_err(|e| e.to_string())?;
    let known = field_names()?;
    check_keys(&table, &known)?;
    let file = SweepFile {
        envs: env_ids(&table)?,
        presets: presets(&table)?,
        variants: variants(&table, &known)?,
        lists: grid_lists(&table, &known)?,
        env_args: env_args(&table)?,
        init_from: init_from(&table)?,
    };
    let mut grid = Grid {
        cells: vec![],
        skipped: vec![],
        study: Study::parse(&table)?,
    };
    for env in &file.envs {
        for preset in &file.presets {
            for (variant, variant_fields) in &file.variants {
                let base = PpoConfig::base(env, *preset).with(variant_fields);
                for combo in combos(&file.lists) {
                    file.add_cell(&mut grid, env, *preset, variant, &base, &combo)?;
                }
            }
        }
    }
    if seed_order(&table)? {
        // A stable sort keeps the grid's order within each seed.
        let seed_of = |c: &Cell| c.config.seed;
        grid.cells.sort_by_key(seed_of);
        for (i, c) in grid.cells.iter_mut().enumerate() {
            c.index = i;
        }
    }
    if grid.cells.is_empty() {
        return Err(format!(
            "every cell of the grid was skipped ({}): give a partial ≤ some horizon, or \"T\"",
            grid.skipped.join(", ")
        ));
    }
    let mut names: Vec<&str> = grid.cells.iter().map(|c| c.name.as_str()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!(
            "two cells share the name {}: a key repeats a value",
            w[0]
        ));
    }
    Ok(grid)
}

/// A sweep file's parts, each checked.
struct SweepFile {
    envs: Vec<String>,
    presets: Vec<Option<Preset>>,
    /// `(name, fields)`; one unnamed, empty variant when the file has none.
    variants: Vec<(String, PpoOverrides)>,
    /// The grid's keys with their values, horizon and partial first, seed last.
    lists: Vec<(String, Vec<toml::Value>)>,
    env_args: crate::env::EnvArgs,
    init_from: Option<String>,
}

impl SweepFile {
    /// Whether `key` takes more than one value (it then shows in the cell names).
    fn multi(&self, key: &str) -> bool {
        self.lists.iter().any(|(k, l)| k == key && l.len() > 1)
    }

    /// Resolves one combination of values over `base` and adds it as a cell, or to the
    /// skipped list (ε > T; the same run listed twice).
    fn add_cell(
        &self,
        grid: &mut Grid,
        env: &str,
        preset: Option<Preset>,
        variant: &str,
        base: &PpoConfig,
        combo: &[(String, toml::Value)],
    ) -> Result<(), String> {
        let fields: toml::Table = combo.iter().cloned().collect();
        let overrides = PpoOverrides::from_table(&fields).map_err(|e| format!("{env}: {e}"))?;
        let cfg = base.with(&overrides);
        // The cell's values as text; `partial = "T"` as the number it stands for.
        let mut values: Vec<(String, String)> = combo
            .iter()
            .map(|(k, v)| match k.as_str() {
                "partial" => (k.clone(), cfg.partial.to_string()),
                _ => (k.clone(), text(v)),
            })
            .collect();
        let mut name = format!("horizon{}-partial{}", cfg.horizon, cfg.partial);
        if !variant.is_empty() {
            name = format!("{variant}-{name}");
            values.insert(0, ("variant".to_string(), variant.to_string()));
        }
        if self.presets.len() > 1 {
            let p = preset.map_or_else(|| "default".to_string(), |p| p.to_string());
            name = format!("{p}-{name}");
        }
        for (k, v) in &values {
            if !["horizon", "partial", "seed"].contains(&k.as_str()) && self.multi(k) {
                name.push_str(&format!("-{k}{v}"));
            }
        }
        let seed = cfg.seed.to_string();
        let run = format!("{name}/seed{seed}");
        let init_from = match &self.init_from {
            Some(t) => Some(fill_init_from(t, env, &run, &seed)?),
            None => None,
        };
        let name = format!("{env}/{run}");
        if let PartialRule::Fixed(e) = cfg.partial
            && e > cfg.horizon
        {
            grid.skipped
                .push(format!("{name} (ε = {e} > T = {})", cfg.horizon));
            return Ok(());
        }
        cfg.validate().map_err(|e| format!("{name}: {e}"))?;
        // `partial = [128, "T"]` at T = 128 names one run twice: run it once.
        if grid.cells.iter().any(|c| c.name == name && c.config == cfg) {
            grid.skipped.push(format!("{name} (listed twice: ε = T)"));
            return Ok(());
        }
        grid.cells.push(Cell {
            index: grid.cells.len(),
            name,
            env: env.to_string(),
            preset,
            values,
            config: cfg,
            env_args: self.env_args.clone(),
            init_from,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_the_product_with_stable_names_and_skips() {
        let g = expand(
            r#"
env = "CartPole-v1"
horizon = [16, 32]
partial = [8, 24, "T"]
seed = [1, 2]
total_steps = 1000
"#,
        )
        .unwrap();
        // 2 T × 3 ε × 2 seeds = 12, minus (T=16, ε=24) × 2 seeds.
        assert_eq!(g.cells.len(), 10);
        assert_eq!(g.skipped.len(), 2);
        assert_eq!(g.cells[0].name, "CartPole-v1/horizon16-partial8/seed1");
        assert!(
            g.cells
                .iter()
                .any(|c| c.name == "CartPole-v1/horizon32-partial32/seed2")
        );
        assert!(g.cells.iter().all(|c| c.config.total_steps == 1000));
        let c = g
            .cells
            .iter()
            .find(|c| c.name == "CartPole-v1/horizon16-partial16/seed1")
            .unwrap();
        assert_eq!(
            (c.config.horizon, c.config.partial),
            (16, PartialRule::Fixed(16))
        );
        assert_eq!(c.config.gamma, 0.98, "the env's tuned defaults underneath");
        // ε = 16 and "T" at T = 16 are one run, not two.
        let g = expand("env = \"CartPole-v1\"\nhorizon = 16\npartial = [16, \"T\"]").unwrap();
        assert_eq!(g.cells.len(), 1);
        assert!(g.skipped[0].contains("listed twice"), "{:?}", g.skipped);
    }

    #[test]
    fn bad_sweep_files_are_refused_with_the_fix() {
        let e = expand("env = \"CartPole-v1\"\nhorizn = [3]").unwrap_err();
        assert!(e.contains("unknown key `horizn`"), "{e}");
        let e = expand("env = \"NoSuch-v0\"").unwrap_err();
        assert!(e.contains("pgae envs"), "{e}");
        let e = expand("env = \"CartPole-v1\"\nseed = []").unwrap_err();
        assert!(e.contains("empty list"), "{e}");
        let e = expand("env = \"CartPole-v1\"\nhorizon = 8\npartial = [16]").unwrap_err();
        assert!(e.contains("every cell of the grid was skipped"), "{e}");
        let e = expand("horizon = 8").unwrap_err();
        assert!(e.contains("needs `env`"), "{e}");
    }

    #[test]
    fn a_study_takes_one_metric_or_a_list() {
        let base = "env = \"CartPole-v1\"\npartial = [8, \"T\"]\nhorizon = 16\n[study]\nhypothesis = \"h\"\n";
        let g = expand(base).unwrap();
        assert_eq!(g.study.unwrap().metric, vec![StudyMetric::FinalReturn]);
        let g = expand(&format!("{base}metric = \"eval_win_rate\"")).unwrap();
        assert_eq!(g.study.unwrap().metric, vec![StudyMetric::EvalWinRate]);
        let g = expand(&format!(
            "{base}metric = [\"eval_win_rate\", \"steps_to_win_rate_50\", \"steps_to_win_rate_90\"]"
        ))
        .unwrap();
        let study = g.study.unwrap();
        assert_eq!(
            study.metric,
            vec![
                StudyMetric::EvalWinRate,
                StudyMetric::StepsToWinRate50,
                StudyMetric::StepsToWinRate90
            ]
        );
        // The grid file (grid.json) keeps the list and reads back.
        let json = serde_json::to_string(&study).unwrap();
        assert!(
            json.contains(
                r#""metric":["eval_win_rate","steps_to_win_rate_50","steps_to_win_rate_90"]"#
            ),
            "{json}"
        );
        assert_eq!(serde_json::from_str::<Study>(&json).unwrap(), study);
        // A grid file of before the lists: one name.
        let old = json.replace(
            r#"["eval_win_rate","steps_to_win_rate_50","steps_to_win_rate_90"]"#,
            r#""win_rate""#,
        );
        assert_eq!(
            serde_json::from_str::<Study>(&old).unwrap().metric,
            vec![StudyMetric::WinRate]
        );
        let e = expand(&format!("{base}metric = \"steps_to_win\"")).unwrap_err();
        assert!(e.contains("steps_to_win_rate_90, or a list"), "{e}");
        let e = expand(&format!("{base}metric = []")).unwrap_err();
        assert!(e.contains("name at least one metric"), "{e}");
    }

    #[test]
    fn seed_order_puts_each_seeds_runs_together() {
        let file = "env = [\"CartPole-v1\", \"Pendulum-v1\"]\nhorizon = 32\npartial = [16, \"T\"]\nseed = [1, 2]\n";
        let names = |g: &Grid| -> Vec<String> { g.cells.iter().map(|c| c.name.clone()).collect() };
        let grid = expand(file).unwrap();
        let by_seed = expand(&format!("{file}order = \"seed\"\n")).unwrap();
        assert_eq!(
            names(&by_seed),
            [
                "CartPole-v1/horizon32-partial16/seed1",
                "CartPole-v1/horizon32-partial32/seed1",
                "Pendulum-v1/horizon32-partial16/seed1",
                "Pendulum-v1/horizon32-partial32/seed1",
                "CartPole-v1/horizon32-partial16/seed2",
                "CartPole-v1/horizon32-partial32/seed2",
                "Pendulum-v1/horizon32-partial16/seed2",
                "Pendulum-v1/horizon32-partial32/seed2",
            ]
        );
        assert_eq!(names(&grid)[1], "CartPole-v1/horizon32-partial16/seed2");
        assert!(by_seed.cells.iter().enumerate().all(|(i, c)| c.index == i));
        let mut a = names(&grid);
        let mut b = names(&by_seed);
        a.sort();
        b.sort();
        assert_eq!(a, b, "the same cells, in another order");
        assert_eq!(expand(&format!("{file}order = \"grid\"\n")).unwrap(), grid);
        let e = expand(&format!("{file}order = \"random\"\n")).unwrap_err();
        assert!(
            e.contains("`order` is \"grid\"") && e.contains("\"seed\""),
            "{e}"
        );
    }

    #[test]
    fn init_from_names_each_cells_first_stage_run() {
        let g = expand(
            r#"
env = "CartPole-v1"
horizon = 32
partial = [16, "T"]
seed = [1, 2]
init_from = "stage1/Pendulum-v1/{run}-{seed}-{env}"
"#,
        )
        .unwrap();
        let from: Vec<_> = g
            .cells
            .iter()
            .map(|c| c.init_from.clone().unwrap())
            .collect();
        assert_eq!(
            from,
            [
                "stage1/Pendulum-v1/horizon32-partial16/seed1-1-CartPole-v1",
                "stage1/Pendulum-v1/horizon32-partial16/seed2-2-CartPole-v1",
                "stage1/Pendulum-v1/horizon32-partial32/seed1-1-CartPole-v1",
                "stage1/Pendulum-v1/horizon32-partial32/seed2-2-CartPole-v1",
            ]
        );
        assert!(
            expand("env = \"CartPole-v1\"").unwrap().cells[0]
                .init_from
                .is_none()
        );
        let e = expand("env = \"CartPole-v1\"\ninit_from = \"a/{name}\"").unwrap_err();
        assert!(e.contains("unknown placeholder `{name}`"), "{e}");
        let e = expand("env = \"CartPole-v1\"\ninit_from = 3").unwrap_err();
        assert!(e.contains("`init_from` is a path"), "{e}");
    }

    #[test]
    #[cfg(feature = "mujoco")] // Hopper-v5
    fn variants_change_the_preset_one_set_of_fields_each() {
        let g = expand(
            r#"
env = "Hopper-v5"
preset = "authors"
seed = [1, 2]
[variant.base]
[variant.epochs2]
update_epochs = 2
[variant.t256]
horizon = 256
partial = 128
"#,
        )
        .unwrap();
        assert_eq!(g.cells.len(), 6);
        let cell = |n: &str| g.cells.iter().find(|c| c.name == n).unwrap();
        let base = cell("Hopper-v5/base-horizon512-partial384/seed1");
        assert_eq!(base.config, {
            let mut c = PpoConfig::preset(Preset::Authors);
            c.seed = 1;
            c
        });
        let e2 = cell("Hopper-v5/epochs2-horizon512-partial384/seed2");
        assert_eq!(e2.config.update_epochs, 2);
        assert_eq!(e2.config.vf_coef, 4.0, "the rest stays the preset's");
        assert_eq!(e2.values[0], ("variant".into(), "epochs2".into()));
        let t = cell("Hopper-v5/t256-horizon256-partial128/seed1");
        assert_eq!(
            (t.config.horizon, t.config.partial),
            (256, PartialRule::Fixed(128))
        );
        let e = expand("env = \"Hopper-v5\"\nseed = 1\n[variant.a]\nseed = 2").unwrap_err();
        assert!(e.contains("both by variant `a`"), "{e}");
        let e = expand("env = \"Hopper-v5\"\n[variant.a]\nepochs = 2").unwrap_err();
        assert!(e.contains("unknown field `epochs` in variant `a`"), "{e}");
        let e = expand("env = \"Hopper-v5\"\nvariant = 3").unwrap_err();
        assert!(e.contains("table of tables"), "{e}");
    }

    /// A factorial study: three variants × two bootstraps × seeds; its family counts each
    /// pair in each bootstrap and one interaction per env. The study folder's own file (#46)
    /// expands to its 240 runs and 20 comparisons with the MuJoCo tasks.
    #[test]
    fn a_factorial_study_expands_and_declares_its_family() {
        let text = r#"
env = "CartPole-v1"
bootstrap = ["zero", "value"]
seed = [1, 2]
[variant.plain512]
horizon = 512
partial = 512
[variant.partial256]
horizon = 512
partial = 256
[variant.plain256]
horizon = 256
partial = 256
[study]
hypothesis = "h"
compare = "variant"
pairs = [["partial256", "plain512"], ["partial256", "plain256"]]
interaction = { key = "bootstrap", levels = ["zero", "value"], pair = ["partial256", "plain512"] }
"#;
        let g = expand(text).unwrap();
        assert_eq!(g.cells.len(), 12);
        let c = g
            .cells
            .iter()
            .find(|c| c.name == "CartPole-v1/plain256-horizon256-partial256-bootstrapzero/seed2")
            .expect("named cell");
        assert_eq!(
            (c.config.horizon, c.config.bootstrap),
            (256, crate::gae::Bootstrap::Zero)
        );
        let study = g.study.as_ref().unwrap();
        assert_eq!(crate::experiments::study::declared(&g, study), 2 * 2 + 1);
        // Mistakes name the fix.
        for (bad, says) in [
            (
                "interaction = { key = \"gamma\", levels = [\"a\", \"b\"], pair = [\"x\", \"y\"] }",
                "not a key of the sweep file",
            ),
            (
                "interaction = { key = \"variant\", levels = [\"a\", \"b\"], pair = [\"x\", \"y\"] }",
                "another grid key",
            ),
            (
                "interaction = { key = \"bootstrap\", levels = [\"a\", \"a\"], pair = [\"x\", \"y\"] }",
                "must differ",
            ),
            ("pairs = [[\"x\", \"x\"]]", "with itself"),
        ] {
            let t = text.replace(
                "pairs = [[\"partial256\", \"plain512\"], [\"partial256\", \"plain256\"]]\ninteraction = { key = \"bootstrap\", levels = [\"zero\", \"value\"], pair = [\"partial256\", \"plain512\"] }",
                bad,
            );
            let e = expand(&t).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
        #[cfg(feature = "mujoco")]
        {
            let g = expand(include_str!(
                "../../results/mujoco-bootstrap-factorial/sweep.toml"
            ))
            .unwrap();
            assert_eq!(g.cells.len(), 240);
            let study = g.study.as_ref().unwrap();
            assert_eq!(crate::experiments::study::declared(&g, study), 20);
        }
    }

    #[test]
    fn the_shipped_sweep_files_expand() {
        // Every example sweep and every study's sweep file under results/: the grid holds
        // (or skips, saying why) exactly the product of its lists, envs, presets and variants.
        let root = env!("CARGO_MANIFEST_DIR");
        let mut paths: Vec<std::path::PathBuf> =
            std::fs::read_dir(format!("{root}/examples/sweeps"))
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
        for e in std::fs::read_dir(format!("{root}/results")).unwrap() {
            let p = e.unwrap().path().join("sweep.toml");
            if p.exists() {
                paths.push(p);
            }
        }
        let (mut expanded, mut mujoco) = (0, 0);
        for path in &paths {
            let text = std::fs::read_to_string(path).unwrap();
            let table: toml::Table = toml::from_str(&text).unwrap();
            let len = |v: &toml::Value| v.as_array().map_or(1, Vec::len);
            let variants = table
                .get("variant")
                .and_then(|v| v.as_table())
                .map_or(1, |t| t.len());
            let expected: usize = variants
                * table
                    .iter()
                    .filter(|(k, _)| {
                        !["variant", "env_args", "study", "init_from", "order"]
                            .contains(&k.as_str())
                    })
                    .map(|(_, v)| len(v))
                    .product::<usize>();
            match expand(&text) {
                Ok(g) => {
                    assert_eq!(
                        g.cells.len() + g.skipped.len(),
                        expected,
                        "{}",
                        path.display()
                    );
                    assert!(!g.cells.is_empty(), "{}", path.display());
                    assert_eq!(
                        g.study.is_some(),
                        table.contains_key("study"),
                        "{}",
                        path.display()
                    );
                    expanded += 1;
                }
                // MuJoCo sweeps need the `mujoco` feature's environments: only those may fail so.
                Err(e)
                    if e.contains("unknown environment")
                        && !cfg!(feature = "mujoco")
                        && text.contains("-v5") =>
                {
                    mujoco += 1
                }
                Err(e) => panic!("{}: {e}", path.display()),
            }
        }
        assert!(
            expanded + mujoco == paths.len() && paths.len() >= 20,
            "{} files",
            paths.len()
        );
        assert!(expanded >= 4);
        #[cfg(feature = "mujoco")]
        {
            // The ablation's `paper` variant is exactly the paper preset.
            let g = expand(include_str!("../../examples/sweeps/hopper-ablation.toml")).unwrap();
            let cell = g
                .cells
                .iter()
                .find(|c| c.name == "Hopper-v5/paper-horizon512-partial256/seed1")
                .unwrap();
            let mut paper = PpoConfig::preset(Preset::Paper);
            paper.seed = 1;
            paper.total_steps = cell.config.total_steps;
            assert_eq!(cell.config, paper);
        }
    }

    #[test]
    fn lists_of_other_fields_and_auto_name_their_cells() {
        let g = expand(
            "env = \"CartPole-v1\"\npartial = [\"auto\", 16]\nlearning_rate = [0.001, 0.0003]",
        )
        .unwrap();
        assert_eq!(g.cells.len(), 4);
        assert!(
            g.cells
                .iter()
                .any(|c| c.name == "CartPole-v1/horizon32-partialauto-learning_rate0.001/seed1")
        );
        assert!(
            g.cells
                .iter()
                .any(|c| c.config.partial == PartialRule::Auto)
        );
    }

    #[test]
    fn legacy_names_of_cells() {
        assert_eq!(
            legacy_name("Hopper-v5/horizon512-partial256/seed3").as_deref(),
            Some("Hopper-v5/T512-e256/seed3")
        );
        assert_eq!(
            legacy_name("Hopper-v5/paper-epochs2-horizon512-partialauto-learning_rate0.001/seed1")
                .as_deref(),
            Some("Hopper-v5/paper-epochs2-T512-eauto-learning_rate0.001/seed1")
        );
        assert_eq!(
            legacy_name("results/a/Hopper-v5/horizon32-partial16/seed1/checkpoint.pgae").as_deref(),
            Some("results/a/Hopper-v5/T32-e16/seed1/checkpoint.pgae")
        );
        assert_eq!(legacy_name("Hopper-v5/T512-e256/seed3"), None);
        assert_eq!(legacy_name("horizonx-partial3"), None);
    }
}
