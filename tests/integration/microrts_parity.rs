//! microRTS through pgae against gym-microrts' own Python env: the games recorded by
//! `tests/golden/gen_microrts.py` (`bash scripts/golden-microrts.sh`) are replayed action by
//! action; observations, masks, source cells, raw rewards and done flags must match exactly.
//! Needs the engine (`bash scripts/fetch-microrts.sh`) and a JVM (`scripts/setup-test-deps.sh`).
#![cfg(feature = "microrts")]

use pgae::env::EnvError;
use pgae::env::microrts::{
    ACTION_COMPONENTS, Bot, MASK_DIM, MicroRtsConfig, MicroRtsVecEnv, OBS_CHANNELS, PLANES,
    parse_id, parse_opponents,
};
use serde_json::Value;

fn golden() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/microrts.json"
    ))
    .expect("tests/golden/microrts.json (bash scripts/golden-microrts.sh writes it)");
    serde_json::from_str(&text).unwrap()
}

/// The opponents of a recorded game: its self-play games (two envs each, first), then its
/// bots.
fn golden_bots(game: &Value) -> Vec<Bot> {
    let selfplay = game["selfplay"].as_u64().unwrap_or(0) as usize;
    std::iter::repeat_n(Bot::SelfPlay, selfplay)
        .chain(
            game["bots"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_str().unwrap().parse().unwrap()),
        )
        .collect()
}

/// The recorded (cell, mask as hex) pairs of env `e` at `step`.
fn golden_mask(step: &Value, e: usize) -> Vec<(usize, String)> {
    step["mask"][e]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m[0].as_u64().unwrap() as usize,
                m[1].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// The recorded actions of env `e` at `step`: (source cell, its 7 components).
fn golden_actions(step: &Value, e: usize) -> Vec<(usize, [i32; 7])> {
    step["actions"][e]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let v: Vec<i32> = a
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap() as i32)
                .collect();
            (v[0] as usize, v[1..].try_into().expect("7 components"))
        })
        .collect()
}

/// The 5 plane values of every cell of env `e` (the argmax of each one-hot group), as the
/// golden file writes them.
fn planes(obs: &[f32], e: usize, cells: usize) -> String {
    let mut s = String::with_capacity(cells * 5);
    for c in 0..cells {
        let cell = &obs[(e * cells + c) * OBS_CHANNELS..][..OBS_CHANNELS];
        let mut off = 0;
        for p in PLANES {
            let g = &cell[off..off + p];
            assert_eq!(
                g.iter().sum::<f32>(),
                1.0,
                "cell {c}: group at {off} not one-hot: {g:?}"
            );
            let v = g.iter().position(|x| *x == 1.0).unwrap();
            s.push(char::from_digit(v as u32, 10).unwrap());
            off += p;
        }
    }
    s
}

fn mask_cells(mask: &[i32], e: usize, cells: usize) -> Vec<(usize, String)> {
    (0..cells)
        .filter_map(|c| {
            let m = &mask[(e * cells + c) * MASK_DIM..][..MASK_DIM];
            if !m.iter().any(|b| *b != 0) {
                return None;
            }
            // 78 bits as one hex number, bit i = entry i (as gen_microrts.py's mask_hex).
            let mut digits = Vec::new();
            for chunk in m.chunks(4) {
                let d = chunk
                    .iter()
                    .enumerate()
                    .fold(0u32, |a, (i, b)| a | ((*b as u32) << i));
                digits.push(char::from_digit(d, 16).unwrap());
            }
            while digits.len() > 1 && *digits.last().unwrap() == '0' {
                digits.pop();
            }
            digits.reverse();
            Some((c, digits.into_iter().collect()))
        })
        .collect()
}

#[test]
fn games_match_gym_microrts_step_by_step() {
    let g = golden();
    for game in g["games"].as_array().unwrap() {
        let name = game["name"].as_str().unwrap();
        let bots = golden_bots(game);
        let mut cfg = MicroRtsConfig::new(game["map"].as_str().unwrap(), bots);
        cfg.max_steps = game["max_steps"].as_u64().unwrap() as usize;
        let mut env = MicroRtsVecEnv::new(cfg).unwrap_or_else(|e| panic!("{e}"));
        let n = env.num_envs();
        assert_eq!(n, game["reset_obs"].as_array().unwrap().len(), "{name}");
        let cells = env.height() * env.width();
        assert_eq!(env.height(), game["height"].as_u64().unwrap() as usize);
        assert_eq!(env.width(), game["width"].as_u64().unwrap() as usize);
        let obs = env.reset().unwrap().to_vec();
        for e in 0..n {
            assert_eq!(
                planes(&obs, e, cells),
                game["reset_obs"][e],
                "{name}: reset obs of env {e}"
            );
        }
        let (mut terminations, mut truncations) = (0, 0);
        for (t, step) in game["steps"].as_array().unwrap().iter().enumerate() {
            let mut actions = vec![0i32; n * cells * 7];
            for e in 0..n {
                let want = golden_mask(step, e);
                assert_eq!(
                    mask_cells(env.mask(), e, cells),
                    want,
                    "{name}: mask, env {e}, step {t}"
                );
                let source: Vec<usize> =
                    (0..cells).filter(|c| env.source()[e * cells + c]).collect();
                let want_source: Vec<usize> = step["source"][e]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| c.as_u64().unwrap() as usize)
                    .collect();
                assert_eq!(
                    source, want_source,
                    "{name}: source cells, env {e}, step {t}"
                );
                for (c, a) in golden_actions(step, e) {
                    actions[(e * cells + c) * 7..][..7].copy_from_slice(&a);
                }
            }
            let out = env.step(&actions).unwrap();
            for e in 0..n {
                assert_eq!(
                    planes(out.obs, e, cells),
                    step["obs"][e],
                    "{name}: obs, env {e}, step {t}"
                );
                let raw: Vec<f64> = step["raw_reward"][e]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(
                    out.raw_reward[e].to_vec(),
                    raw,
                    "{name}: raw reward, env {e}, step {t}"
                );
                let w = [10.0, 1.0, 1.0, 0.2, 1.0, 4.0];
                let r: f64 = raw.iter().zip(w).map(|(a, b)| a * b).sum();
                assert!(
                    (out.reward[e] - r).abs() < 1e-12,
                    "{name}: reward, env {e}, step {t}"
                );
                let done = step["done"][e].as_bool().unwrap();
                assert_eq!(
                    out.terminated[e] || out.truncated[e],
                    done,
                    "{name}: done, env {e}, step {t}"
                );
                assert!(!(out.terminated[e] && out.truncated[e]));
                if done {
                    // A decided game terminates; an undecided one ends only at the cut.
                    assert_eq!(
                        out.terminated[e],
                        raw[0] != 0.0,
                        "{name}: env {e}, step {t}"
                    );
                }
                terminations += out.terminated[e] as usize;
                truncations += out.truncated[e] as usize;
            }
        }
        if name == "8x8" {
            // The recording holds both kinds of ends (the generator prints them).
            assert!(
                terminations >= 1 && truncations >= 1,
                "{terminations} / {truncations}"
            );
        }
        if name == "8x8-selfplay" {
            // Both players' views of one game (owners swapped) and a cut that ends it for
            // both at once.
            assert_ne!(game["reset_obs"][0], game["reset_obs"][1]);
            assert!(truncations >= 2, "{truncations}");
        }
    }
}

#[test]
fn bad_input_gets_typed_errors() {
    let mut cfg = MicroRtsConfig::new("basesWorkers8x8", vec![Bot::PassiveAI]);
    let e = MicroRtsVecEnv::new(MicroRtsConfig::new("noSuchMap", vec![Bot::PassiveAI]))
        .err()
        .unwrap();
    assert!(e.to_string().contains("no map `noSuchMap`"), "{e}");
    cfg.max_steps = 0;
    assert!(MicroRtsVecEnv::new(cfg.clone()).is_err());
    cfg.max_steps = 100;
    let mut env = MicroRtsVecEnv::new(cfg).unwrap();
    let cells = env.height() * env.width();
    // Stepping before reset, a wrong length and a component out of range are refused.
    assert!(matches!(
        env.step(&vec![0; cells * 7]),
        Err(EnvError::NotReset { .. })
    ));
    env.reset().unwrap();
    let e = env.step(&[0; 3]).err().unwrap();
    assert!(e.to_string().contains("values"), "{e}");
    let mut a = vec![0i32; cells * 7];
    a[7 + 6] = 49; // attack cell component of cell 1: 0..49
    let e = env.step(&a).err().unwrap().to_string();
    assert!(e.contains("component 6") && e.contains("cell 1"), "{e}");
    // An action the mask forbids (move into a wall, at every cell) is dropped by the engine.
    let mut a = vec![0i32; cells * 7];
    for c in 0..cells {
        a[c * 7] = 1; // move
        a[c * 7 + 1] = 0; // north
    }
    env.step(&a).unwrap();
    env.step(&a).unwrap();
    assert!(ACTION_COMPONENTS.iter().sum::<usize>() == MASK_DIM);
}

#[test]
fn ids_and_opponents_parse_with_the_fix_in_the_error() {
    let (map, bot) = parse_id("MicroRTS-basesWorkers16x16-vs-CoacAI").unwrap();
    assert_eq!((map.as_str(), bot), ("basesWorkers16x16", Bot::CoacAI));
    assert!(
        parse_id("MicroRTS-basesWorkers16x16")
            .unwrap_err()
            .to_string()
            .contains("-vs-")
    );
    let e = parse_id("MicroRTS-x-vs-Nobody").unwrap_err().to_string();
    assert!(e.contains("CoacAI") && e.contains("Nobody"), "{e}");
    let o = parse_opponents("CoacAI:18,RandomBiasedAI:2,LightRush:2,WorkerRush:2").unwrap();
    assert_eq!(o.len(), 24);
    assert_eq!(o.iter().filter(|b| **b == Bot::CoacAI).count(), 18);
    assert_eq!(o[23], Bot::WorkerRush);
    assert!(
        parse_opponents("CoacAI:x")
            .unwrap_err()
            .contains("BOT:COUNT")
    );
    assert!(parse_opponents("").is_err());
}

#[test]
fn every_bot_starts_and_plays() {
    // Each bot's class loads and plays (a missing jar is a Java exception, named): against an
    // agent that does nothing, every bot but PassiveAI changes the board within 100 steps
    // (trains, moves or harvests), and every observation stays one-hot (one value per plane
    // group and cell: 5 of the 27 channels set).
    let mut env = MicroRtsVecEnv::new(MicroRtsConfig::new("basesWorkers8x8", Bot::ALL.to_vec()))
        .unwrap_or_else(|e| panic!("{e}"));
    let start = env.reset().unwrap().to_vec();
    let cells = env.height() * env.width();
    let per_env = cells * pgae::env::microrts::OBS_CHANNELS;
    let mut changed = vec![false; Bot::ALL.len()];
    for _ in 0..100 {
        env.step(&vec![0; Bot::ALL.len() * cells * 7]).unwrap();
        let obs = env.obs();
        for (i, c) in changed.iter_mut().enumerate() {
            let (now, then) = (
                &obs[i * per_env..][..per_env],
                &start[i * per_env..][..per_env],
            );
            *c |= now != then;
            for cell in now.chunks_exact(pgae::env::microrts::OBS_CHANNELS) {
                assert_eq!(cell.iter().sum::<f32>(), 5.0, "{:?}: {cell:?}", Bot::ALL[i]);
            }
        }
    }
    for (bot, c) in Bot::ALL.iter().zip(&changed) {
        assert_eq!(*c, *bot != Bot::PassiveAI, "{bot:?} changed the board: {c}");
    }
}

/// One `MicroRtsGame` per game of a recording (a bot game seats one agent, a self-play game
/// two) in pgae's `VecEnv`.
fn games_vec_env(game: &Value) -> pgae::env::VecEnv {
    use pgae::env::microrts::MicroRtsGame;
    use pgae::env::{Env, Parallelism, VecEnv};
    let envs: Vec<Box<dyn Env>> = golden_bots(game)
        .iter()
        .map(|b| {
            let mut cfg = MicroRtsConfig::new(game["map"].as_str().unwrap(), vec![*b]);
            cfg.max_steps = game["max_steps"].as_u64().unwrap() as usize;
            Box::new(MicroRtsGame::new(cfg).unwrap()) as Box<dyn Env>
        })
        .collect();
    VecEnv::from_envs(envs, Parallelism::Threads).unwrap()
}

#[test]
fn one_game_per_env_through_vec_env_replays_the_recording() {
    // The same recorded games, each env its own engine client (`MicroRtsGame`, what
    // `env::make("MicroRTS-…")` builds) stepped by pgae's VecEnv with its auto-reset.
    let g = golden();
    for game in [&g["games"][0], &g["games"][2]] {
        let name = game["name"].as_str().unwrap();
        let mut v = games_vec_env(game);
        let n = v.num_envs();
        assert_eq!(n, game["reset_obs"].as_array().unwrap().len(), "{name}");
        assert_eq!(
            v.spec().action_space.flat_dim(),
            game["height"].as_u64().unwrap() as usize
                * game["width"].as_u64().unwrap() as usize
                * 7
        );
        let obs = v.reset(Some(0)).unwrap().to_vec();
        let cells = obs.len() / n / OBS_CHANNELS;
        for e in 0..n {
            assert_eq!(planes(&obs, e, cells), game["reset_obs"][e], "{name}");
        }
        let mut dones = 0;
        for (t, step) in game["steps"].as_array().unwrap().iter().enumerate() {
            let mut actions = vec![0f32; n * cells * 7];
            for e in 0..n {
                let want = golden_mask(step, e);
                let mask = v.action_mask(e).expect("microRTS games have masks");
                assert_eq!(
                    mask_cells(mask, 0, cells),
                    want,
                    "{name}: mask, env {e}, step {t}"
                );
                for (c, a) in golden_actions(step, e) {
                    let a = a.map(|x| x as f32);
                    actions[(e * cells + c) * 7..][..7].copy_from_slice(&a);
                }
            }
            let s = v.step(&actions, None).unwrap();
            for e in 0..n {
                assert_eq!(
                    planes(s.obs, e, cells),
                    step["obs"][e],
                    "{name}: obs, env {e}, step {t}"
                );
                let done = step["done"][e].as_bool().unwrap();
                assert_eq!(
                    s.terminated[e] || s.truncated[e],
                    done,
                    "{name}: done, env {e}, step {t}"
                );
                let raw = &s.reward_terms[e * 6..(e + 1) * 6];
                let want: Vec<f64> = step["raw_reward"][e]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(raw, &want[..], "{name}: raw reward, env {e}, step {t}");
                dones += done as usize;
            }
        }
        assert!(dones >= 2, "{name}");
        if name == "8x8-selfplay" {
            // The seats of one game step together.
            let mut active = vec![true; n];
            active[1] = false;
            let e = v
                .step(&vec![0f32; n * cells * 7], Some(&active))
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("step them together"), "{e}");
        }
    }
    let mut v = games_vec_env(&g["games"][0]);
    let n = v.num_envs();
    v.reset(Some(0)).unwrap();
    let cells = v.obs().len() / n / OBS_CHANNELS;
    // A fractional or out-of-range component is refused with the space in the message.
    let mut bad = vec![0f32; n * cells * 7];
    bad[6] = 49.0;
    let e = v.step(&bad, None).err().unwrap().to_string();
    assert!(e.contains("component 6"), "{e}");
    // A game cannot be restored: the env says so (a resumed run starts fresh games), and a
    // restore is refused with that reason.
    let mut one = pgae::env::make("MicroRTS-basesWorkers8x8-vs-PassiveAI").unwrap();
    assert!(!one.restores_state());
    let snap = one.snapshot();
    assert!(
        one.restore(&snap)
            .unwrap_err()
            .to_string()
            .contains("starts fresh games")
    );
}
