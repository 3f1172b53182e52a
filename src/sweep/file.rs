//! A sweep file's keys, each read and checked on its own: the envs, presets, variants, the
//! grid's lists, `[env_args]`, `init_from`, `order`; every error names the key and the fix.

use crate::ppo::{PpoConfig, PpoOverrides, Preset};

/// The keys a sweep file may hold besides the PpoConfig fields.
pub(super) const OWN_KEYS: [&str; 7] = [
    "env",
    "preset",
    "variant",
    "env_args",
    "init_from",
    "study",
    "order",
];

/// `init_from` with `{run}`, `{env}` and `{seed}` filled in for one cell.
pub(super) fn fill_init_from(
    template: &str,
    env: &str,
    run: &str,
    seed: &str,
) -> Result<String, String> {
    let out = template
        .replace("{run}", run)
        .replace("{env}", env)
        .replace("{seed}", seed);
    if let Some(i) = out.find('{') {
        let rest = &out[i..];
        let end = rest.find('}').map_or(rest.len(), |j| j + 1);
        return Err(format!(
            "init_from: unknown placeholder `{}`: use {{run}} (the cell's name without its env, \
             e.g. horizon512-partial256/seed1), {{env}} or {{seed}}",
            &rest[..end]
        ));
    }
    Ok(out)
}

pub(super) fn as_list(key: &str, v: &toml::Value) -> Result<Vec<toml::Value>, String> {
    match v {
        toml::Value::Array(a) if a.is_empty() => Err(format!(
            "`{key}` is an empty list: give at least one value (or remove the key)"
        )),
        toml::Value::Array(a) => Ok(a.clone()),
        other => Ok(vec![other.clone()]),
    }
}

pub(super) fn text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The PpoConfig fields, by name.
pub(super) fn field_names() -> Result<Vec<String>, String> {
    Ok(toml::Table::try_from(PpoConfig::default())
        .map_err(|e| e.to_string())?
        .keys()
        .cloned()
        .collect())
}

pub(super) fn check_keys(table: &toml::Table, known: &[String]) -> Result<(), String> {
    match table
        .keys()
        .find(|k| !OWN_KEYS.contains(&k.as_str()) && !known.contains(k))
    {
        Some(k) => Err(format!(
            "unknown key `{k}` in the sweep file: use env, preset, or a field of `pgae train --help` ({})",
            known.join(", ")
        )),
        None => Ok(()),
    }
}

pub(super) fn env_ids(table: &toml::Table) -> Result<Vec<String>, String> {
    let envs = as_list(
        "env",
        table
            .get("env")
            .ok_or("the sweep file needs `env` (an environment id or a list of them)")?,
    )?;
    let registry: Vec<&str> = crate::env::registry().iter().map(|e| e.id).collect();
    envs.iter()
        .map(|e| {
            let id = e
                .as_str()
                .ok_or_else(|| format!("`env` values are strings, got {e}"))?;
            // microRTS ids name a map and a bot: any pair, checked when the run starts.
            if !registry.contains(&id) && !id.starts_with("MicroRTS-") {
                return Err(format!(
                    "unknown environment `{id}` in the sweep file; `pgae envs` lists this build's"
                ));
            }
            Ok(id.to_string())
        })
        .collect()
}

pub(super) fn env_args(table: &toml::Table) -> Result<crate::env::EnvArgs, String> {
    match table.get("env_args") {
        None => Ok(Default::default()),
        Some(toml::Value::Table(t)) => Ok(t.iter().map(|(k, v)| (k.clone(), text(v))).collect()),
        Some(_) => {
            Err("`env_args` is a table: write `[env_args]` and KEY = VALUE lines below".into())
        }
    }
}

/// Whether the file asks for `order = "seed"` (each seed's runs together).
pub(super) fn seed_order(table: &toml::Table) -> Result<bool, String> {
    match table.get("order").map(|v| v.as_str()) {
        None | Some(Some("grid")) => Ok(false),
        Some(Some("seed")) => Ok(true),
        Some(_) => Err(format!(
            "`order` is \"grid\" (the last key varies fastest, the default) or \"seed\" (each \
             seed's runs together, so a study stopped halfway holds complete pairs), got {}",
            table["order"]
        )),
    }
}

pub(super) fn init_from(table: &toml::Table) -> Result<Option<String>, String> {
    match table.get("init_from") {
        None => Ok(None),
        Some(toml::Value::String(s)) if !s.trim().is_empty() => Ok(Some(s.clone())),
        Some(_) => Err(
            "`init_from` is a path (a string): the run folder whose policy each cell \
             starts from, e.g. \"results/stage1/<env>/{run}\""
                .into(),
        ),
    }
}

pub(super) fn presets(table: &toml::Table) -> Result<Vec<Option<Preset>>, String> {
    let Some(v) = table.get("preset") else {
        return Ok(vec![None]);
    };
    as_list("preset", v)?
        .iter()
        .map(|p| {
            let s = p
                .as_str()
                .ok_or_else(|| format!("`preset` values are strings, got {p}"))?;
            if s == "default" || s == "env" {
                Ok(None)
            } else {
                s.parse().map(Some)
            }
        })
        .collect()
}

pub(super) fn variants(
    table: &toml::Table,
    known: &[String],
) -> Result<Vec<(String, PpoOverrides)>, String> {
    let t = match table.get("variant") {
        None => return Ok(vec![(String::new(), PpoOverrides::default())]),
        Some(toml::Value::Table(t)) if t.is_empty() => {
            return Err(
                "`[variant]` has no variants: add `[variant.NAME]` tables or remove it".into(),
            );
        }
        Some(toml::Value::Table(t)) => t,
        Some(_) => return Err("`variant` is a table of tables: `[variant.NAME]`".into()),
    };
    t.iter()
        .map(|(name, v)| {
            let fields = v.as_table().ok_or_else(|| {
                format!("variant `{name}` is not a table: write `[variant.{name}]` and its fields below")
            })?;
            if let Some(k) = fields.keys().find(|k| !known.contains(k)) {
                return Err(format!(
                    "unknown field `{k}` in variant `{name}`: use a field of `pgae train --help`"
                ));
            }
            if let Some(k) = fields.keys().find(|k| table.contains_key(*k)) {
                return Err(format!(
                    "`{k}` is set both by variant `{name}` and at the top of the sweep file: keep one"
                ));
            }
            if name.is_empty() || name.contains(['/', '\\', ' ']) {
                return Err(format!(
                    "variant name `{name}` cannot name a folder: use letters, digits, - or _"
                ));
            }
            let o = PpoOverrides::from_table(fields).map_err(|e| format!("variant `{name}`: {e}"))?;
            Ok((name.clone(), o))
        })
        .collect()
}

/// The grid's keys in a fixed order (horizon, partial, the rest as in PpoConfig, seed last),
/// each with its list of values.
pub(super) fn grid_lists(
    table: &toml::Table,
    known: &[String],
) -> Result<Vec<(String, Vec<toml::Value>)>, String> {
    let (first, last) = (["horizon", "partial"], ["seed"]);
    let middle = known
        .iter()
        .map(String::as_str)
        .filter(|k| !first.contains(k) && !last.contains(k));
    first
        .into_iter()
        .chain(middle)
        .chain(last)
        .filter(|k| table.contains_key(*k))
        .map(|k| Ok((k.to_string(), as_list(k, &table[k])?)))
        .collect()
}

/// Every combination of one value per key, the last key varying fastest.
pub(super) fn combos(lists: &[(String, Vec<toml::Value>)]) -> Vec<Vec<(String, toml::Value)>> {
    let mut out: Vec<Vec<(String, toml::Value)>> = vec![vec![]];
    for (k, list) in lists {
        out = out
            .into_iter()
            .flat_map(|c| {
                list.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((k.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    out
}
