//! What a set of games is: the id `MicroRTS-<map>-vs-<Bot>`, the map files, the env arguments.

use super::*;
use crate::env::EnvError;
use std::path::{Path, PathBuf};

/// What a set of microRTS games is: map, opponents (one per env), limits and rewards.
#[derive(Debug, Clone, PartialEq)]
pub struct MicroRtsConfig {
    /// A map name (`basesWorkers16x16`: looked up under `maps/`) or a path relative to the
    /// engine folder (`maps/16x16/basesWorkers16x16.xml`).
    pub map: String,
    /// The bot each env plays against, in order; a [`Bot::SelfPlay`] entry is one game the
    /// policy plays against itself, two envs (player 0, then player 1), placed before the
    /// bot envs (the engine's order).
    pub opponents: Vec<Bot>,
    pub max_steps: usize,
    pub reward_weights: [f64; 6],
    /// The engine folder (`microrts.jar`, `lib/bots`, `maps`); `None`: [`default_root`].
    pub root: Option<PathBuf>,
    /// Threads the engine steps the games on (0: on the calling thread).
    pub threads: usize,
}

impl MicroRtsConfig {
    pub fn new(map: &str, opponents: Vec<Bot>) -> Self {
        MicroRtsConfig {
            map: map.to_string(),
            opponents,
            max_steps: DEFAULT_MAX_STEPS,
            reward_weights: DEFAULT_REWARD_WEIGHTS,
            root: None,
            threads: 0,
        }
    }

    /// The games an env id names: `MicroRTS-<map>-vs-<Bot>`, `n` envs against that bot.
    pub fn from_id(id: &str, n: usize) -> Result<Self, EnvError> {
        let (map, bot) = parse_id(id)?;
        Ok(Self::new(&map, vec![bot; n]))
    }

    /// Game `index` of `id` with keyword arguments (`--env-arg KEY=VALUE`): `opponents`
    /// (a mix as [`parse_opponents`] reads it; game i plays the (i mod length)-th bot of the
    /// list, so `CoacAI:18,RandomBiasedAI:2,LightRush:2,WorkerRush:2` over 24 envs is the
    /// reference mix), `max_steps` (the engine's time limit, default 2000) and
    /// `reward_weights` (6 numbers, default `10,1,1,0.2,1,4`).
    pub fn from_args(id: &str, args: &crate::env::EnvArgs, index: usize) -> Result<Self, EnvError> {
        let mut c = Self::from_id(id, 1)?;
        let bad = |why: String| EnvError::Backend {
            env: id.to_string(),
            reason: why,
        };
        for (k, v) in args {
            match k.as_str() {
                "opponents" => {
                    let mix = parse_opponents(v).map_err(bad)?;
                    c.opponents = vec![mix[index % mix.len()]];
                }
                "max_steps" => {
                    c.max_steps = v.parse::<usize>().ok().filter(|x| *x > 0).ok_or_else(|| {
                        bad(format!(
                            "max_steps = `{v}`: give a whole number of steps ≥ 1"
                        ))
                    })?;
                }
                "reward_weights" => {
                    let w: Vec<f64> = v
                        .split(',')
                        .map(|x| x.trim().parse::<f64>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| bad(format!("reward_weights = `{v}`: give 6 numbers")))?;
                    c.reward_weights = w.try_into().map_err(|w: Vec<f64>| {
                        bad(format!(
                            "reward_weights: give 6 numbers ({}), got {}",
                            REWARD_NAMES.join(", "),
                            w.len()
                        ))
                    })?;
                }
                _ => {
                    return Err(bad(format!(
                        "unknown argument `{k}`: microRTS takes opponents, max_steps, \
                         reward_weights"
                    )));
                }
            }
        }
        Ok(c)
    }

    /// The environment id of these games (the first opponent names it).
    pub fn id(&self) -> String {
        let map = Path::new(&self.map)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.map.clone());
        let bot = self.opponents.first().map(|b| b.name()).unwrap_or("none");
        crate::env::microrts_id(&map, bot)
    }
}

/// Splits `MicroRTS-<map>-vs-<Bot>` into the map name and the bot.
pub fn parse_id(id: &str) -> Result<(String, Bot), EnvError> {
    let bad = |why: String| EnvError::Backend {
        env: id.to_string(),
        reason: why,
    };
    let (map, bot) = crate::env::split_microrts_id(id)
        .ok_or_else(|| bad("a microRTS id is `MicroRTS-<map>-vs-<Bot>`, e.g. `MicroRTS-basesWorkers16x16-vs-CoacAI`".into()))?;
    let bot = bot.parse::<Bot>().map_err(bad)?;
    if map.is_empty() {
        return Err(bad("the map name is empty".into()));
    }
    Ok((map.to_string(), bot))
}

/// The engine folder's path of a map: a path ending in `.xml` as given, else the first
/// `maps/**/<name>.xml`. The error lists maps with a similar name.
pub fn find_map(root: &Path, map: &str) -> Result<String, EnvError> {
    let bad = |reason: String| EnvError::Backend {
        env: format!("MicroRTS map {map}"),
        reason,
    };
    if map.ends_with(".xml") {
        if root.join(map).is_file() {
            return Ok(map.to_string());
        }
        return Err(bad(format!("no file {}", root.join(map).display())));
    }
    let mut all = Vec::new();
    let mut stack = vec![root.join("maps")];
    while let Some(dir) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "xml") {
                all.push(p);
            }
        }
    }
    if all.is_empty() {
        return Err(bad(format!(
            "no maps under {}: run `bash scripts/fetch-microrts.sh`",
            root.join("maps").display()
        )));
    }
    all.sort();
    if let Some(p) = all.iter().find(|p| p.file_stem().is_some_and(|s| s == map)) {
        return Ok(p
            .strip_prefix(root)
            .unwrap_or(p)
            .to_string_lossy()
            .into_owned());
    }
    let key = map.to_ascii_lowercase();
    let similar: Vec<String> = all
        .iter()
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .filter(|s| {
            let s = s.to_ascii_lowercase();
            s.contains(&key) || key.contains(&s) || s.get(..6) == key.get(..6)
        })
        .take(12)
        .collect();
    Err(bad(format!(
        "no map `{map}` under {}{}",
        root.join("maps").display(),
        if similar.is_empty() {
            String::new()
        } else {
            format!("; similar: {}", similar.join(", "))
        }
    )))
}

/// Width and height of a map file (`<rts.PhysicalGameState width=".." height="..">`).
pub fn map_size(file: &Path) -> Result<(usize, usize), EnvError> {
    let bad = |reason: String| EnvError::Backend {
        env: format!("MicroRTS map {}", file.display()),
        reason,
    };
    let text = std::fs::read_to_string(file).map_err(|e| bad(e.to_string()))?;
    let head = text
        .find("PhysicalGameState")
        .map(|i| &text[i..])
        .and_then(|t| t.find('>').map(|j| &t[..j]))
        .ok_or_else(|| bad("not a microRTS map (no rts.PhysicalGameState element)".into()))?;
    let attr = |name: &str| -> Result<usize, EnvError> {
        let key = format!("{name}=\"");
        let i = head
            .find(&key)
            .ok_or_else(|| bad(format!("no {name} attribute")))?;
        let v = &head[i + key.len()..];
        v[..v.find('"').unwrap_or(v.len())]
            .parse()
            .map_err(|_| bad(format!("{name} is not a whole number")))
    };
    Ok((attr("width")?, attr("height")?))
}
