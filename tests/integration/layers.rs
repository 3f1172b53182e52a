//! The house's floors, checked on the source: no module imports from a room above its own
//! (ARCHITECTURE.md's map), so no circle can form. Each room named here is placed on a floor;
//! a new room must be placed before this test passes. Read from `crate::…` and `super::…`
//! paths outside comments and before a file's `#[cfg(test)]` (tests may reach anywhere).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The library's rooms, lowest floor first.
const TOP: &[&[&str]] = &[
    &["gae", "palette"],
    &["env"],
    &["ppo"],
    &["events", "sweep"],
    &["trainer"],
    &["telemetry"],
    &["experiments"],
    &["app"],
];

/// `ppo`'s rooms, lowest first (its `mod.rs` is the hall every room may use).
const PPO: &[&[&str]] = &[
    &["fused", "device", "normalize", "buffer", "config"],
    &["model"],
    &["gridnet"],
    &["policy"],
    &["agent"],
];

/// The module path of a file under `src/` (`ppo/fused/mod.rs` → `ppo::fused`).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// Every `.rs` file under `dir`.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module paths a file's code names: `crate::a::b…` as `[a, b, …]`, `super::x` resolved
/// against the file's own module.
fn imports(module: &[String], text: &str) -> Vec<Vec<String>> {
    let code: String = code_before_tests(text)
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    // The identifiers of a path up to the first character that is not `::` or part of one.
    let path_at = |rest: &str| -> Vec<String> {
        let mut out = vec![];
        for seg in rest.split("::") {
            let id: String = seg
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if id.is_empty() {
                break;
            }
            let whole = id.len() == seg.len();
            out.push(id);
            if !whole {
                break;
            }
        }
        out
    };
    let mut out = vec![];
    for (i, _) in code.match_indices("crate::") {
        let before = code[..i].chars().last();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        out.push(path_at(&code[i + 7..]));
    }
    // `super::` in `a/b.rs` (module a::b) is `a`; in `a/mod.rs` (module a) it is the root.
    let parent: Vec<String> = module[..module.len().saturating_sub(1)].to_vec();
    for (i, _) in code.match_indices("super::") {
        let before = code[..i].chars().last();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let mut p = parent.clone();
        p.extend(path_at(&code[i + 7..]));
        out.push(p);
    }
    out
}

fn floor_of(floors: &[&[&str]], room: &str) -> Option<usize> {
    floors.iter().position(|f| f.contains(&room))
}

/// (file, its room, the room it reaches up to) for every import that climbs, within `prefix`.
fn upward(floors: &[&[&str]], prefix: &[&str]) -> (Vec<String>, Vec<String>) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = vec![];
    files(&src, &mut all);
    let (mut climbs, mut unplaced) = (vec![], vec![]);
    let mut seen: BTreeMap<String, ()> = BTreeMap::new();
    for f in all {
        let m = module_of(&src, &f);
        // The binary's modules (cli, bin) use the library by name, not through `crate::`.
        if m.is_empty() || ["main", "lib", "cli", "bin"].contains(&m[0].as_str()) {
            continue;
        }
        if m.len() <= prefix.len() || m[..prefix.len()] != *prefix {
            continue;
        }
        let room = &m[prefix.len()];
        if floor_of(floors, room).is_none() && seen.insert(room.clone(), ()).is_none() {
            unplaced.push(room.clone());
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for imp in imports(&m, &text) {
            if imp.len() <= prefix.len() || imp[..prefix.len()] != *prefix {
                continue;
            }
            let to = &imp[prefix.len()];
            if to == room {
                continue;
            }
            if let (Some(a), Some(b)) = (floor_of(floors, room), floor_of(floors, to))
                && b > a
            {
                climbs.push(format!(
                    "{} ({room}, floor {a}) imports {} (floor {b})",
                    f.strip_prefix(&src).unwrap().display(),
                    imp.join("::")
                ));
            }
        }
    }
    climbs.sort();
    climbs.dedup();
    (climbs, unplaced)
}

#[test]
fn no_room_imports_from_a_floor_above_it() {
    for (floors, prefix) in [(TOP, &[][..]), (PPO, &["ppo"][..])] {
        let (climbs, unplaced) = upward(floors, prefix);
        assert!(
            unplaced.is_empty(),
            "rooms of `{}` not placed on a floor in tests/integration/layers.rs: {unplaced:?}",
            prefix.join("::")
        );
        assert!(
            climbs.is_empty(),
            "imports that climb:\n{}",
            climbs.join("\n")
        );
    }
}

/// The check itself finds a climb: `super::` and `crate::` paths resolved from a file.
#[test]
fn the_import_reader_resolves_super_and_crate_paths() {
    let m: Vec<String> = ["ppo", "fused", "masked"].map(String::from).to_vec();
    let text = "use super::dense::x;\n// use crate::app::y;\nuse crate::ppo::model::Z;\nlet a = pgae_crate::q;\n#[cfg(test)]\nuse crate::app::w;";
    let got = imports(&m, text);
    assert_eq!(
        got,
        vec![
            vec!["ppo".to_string(), "model".into(), "Z".into()],
            vec![
                "ppo".to_string(),
                "fused".into(),
                "dense".into(),
                "x".into()
            ],
        ]
    );
    assert_eq!(floor_of(PPO, "model"), Some(1));
    // With ppo's floors upside down, its real imports (agent → model, …) all climb.
    let reversed: Vec<&[&str]> = PPO.iter().rev().copied().collect();
    let (climbs, unplaced) = upward(&reversed, &["ppo"]);
    assert!(unplaced.is_empty() && climbs.len() >= 4, "{climbs:?}");
    assert!(
        climbs
            .iter()
            .any(|c| c.starts_with("ppo/agent/mod.rs (agent, floor 0) imports ppo::model")),
        "{climbs:?}"
    );
}

/// The lines of a source file before its tests (its first line that starts with
/// `#[cfg(test)]`): what the floors check, and #48's measure, "no source file over 600 lines
/// before its tests".
fn code_before_tests(text: &str) -> impl Iterator<Item = &str> {
    text.lines()
        .take_while(|l| !l.trim_start().starts_with("#[cfg(test)]"))
}

fn lines_before_tests(text: &str) -> usize {
    code_before_tests(text).count()
}

/// Every room fits: no `.rs` file of the library, the binary or the Python crate holds more
/// than 600 lines before its tests (a file that grows past it is split along its concepts,
/// as ARCHITECTURE.md's map names them).
#[test]
fn no_source_file_is_over_600_lines_before_its_tests() {
    const MOST: usize = 600;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = vec![];
    files(&root.join("src"), &mut all);
    files(&root.join("python/src"), &mut all);
    assert!(all.len() > 50, "the walk found {} files", all.len());
    let mut long: Vec<String> = all
        .iter()
        .filter_map(|f| {
            let n = lines_before_tests(&std::fs::read_to_string(f).unwrap());
            (n > MOST).then(|| format!("{} ({n} lines)", f.strip_prefix(root).unwrap().display()))
        })
        .collect();
    long.sort();
    assert!(
        long.is_empty(),
        "over {MOST} lines before their tests: split each along its concepts\n{}",
        long.join("\n")
    );
    // The measure itself: lines up to the first `#[cfg(test)]`, or the whole file.
    assert_eq!(lines_before_tests("a\nb\n#[cfg(test)]\nmod t {}\n"), 2);
    assert_eq!(lines_before_tests("a\nb\nc"), 3);
}
