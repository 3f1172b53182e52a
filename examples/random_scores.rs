//! The random policy's return per environment: uniform random actions (Box: uniform in the
//! bounds; Discrete and MultiDiscrete: uniform values), `EPISODES` full episodes (time limits
//! included) from seed 0, mean and its 95 % t-interval. The numbers `pgae report` normalizes
//! with (random → 0) are these, kept in `configs/scores/random.toml` with the command.
//!
//!     cargo run --release --features mujoco --example random_scores -- 100 Hopper-v5 Ant-v5
//!
//! Prints one TOML table per environment.
use pgae::env::{Parallelism, Space, VecEnv};
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (episodes, ids) = match a.split_first() {
        Some((n, ids)) if !ids.is_empty() => (n.parse::<usize>()?, ids),
        _ => return Err("usage: random_scores EPISODES ENV... (e.g. 100 Hopper-v5)".into()),
    };
    for id in ids {
        let mut v = VecEnv::make(id, 1, Parallelism::Sequential)?;
        v.reset(Some(0))?;
        let mut rng = rand::rngs::SmallRng::seed_from_u64(0);
        let (mut returns, mut ret, mut steps) = (vec![], 0.0f64, 0usize);
        while returns.len() < episodes {
            let act: Vec<f32> = match &v.spec().action_space {
                Space::Box { low, high } => low
                    .iter()
                    .zip(high)
                    .map(|(l, h)| rng.random_range(*l..=*h))
                    .collect(),
                Space::Discrete(k) => vec![rng.random_range(0..*k) as f32],
                Space::MultiDiscrete(ks) => {
                    ks.iter().map(|k| rng.random_range(0..*k) as f32).collect()
                }
            };
            let s = v.step(&act, None)?;
            ret += s.reward[0];
            steps += 1;
            if s.terminated[0] || s.truncated[0] {
                returns.push(ret);
                ret = 0.0;
            }
        }
        let (m, h) = pgae::experiments::stats::mean_ci(&returns);
        println!(
            "[\"{id}\"]\nrandom = {m:.2}    # ± {h:.2} (95 % t-interval), {episodes} episodes, {steps} steps"
        );
    }
    Ok(())
}
