//! The MuJoCo pool against both cores' physics limit, for one task:
//! `cargo run --release --features mujoco --example pool_rates -- [ENV] [N] [THREADS] [ROUNDS]`
//! (defaults Hopper-v5 32 2 3) prints VecEnv's steps/s on a rayon pool of THREADS threads, the
//! same threads' bare `mj_step` × frame_skip running at once (`env::mujoco::pool_rates`), and
//! the ratio, and the pool against THREADS × one thread's bare physics (measured alone);
//! `cargo bench --bench envs` prints the first ratio for every task.

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let id = args.get(1).map_or("Hopper-v5", |s| s.as_str());
    let n: usize = args.get(2).map_or(32, |s| s.parse().expect("N"));
    let threads: usize = args.get(3).map_or(2, |s| s.parse().expect("THREADS"));
    let rounds: usize = args.get(4).map_or(3, |s| s.parse().expect("ROUNDS"));
    let task = pgae::env::mujoco::Task::ALL
        .into_iter()
        .find(|t| t.id() == id)
        .unwrap_or_else(|| panic!("{id}: not a MuJoCo task"));
    let (pool, bare) = pgae::env::mujoco::pool_rates(task, n, threads, 32_000, rounds).unwrap();
    let (_, single) = pgae::env::mujoco::step_rates(task, 4_000, rounds).unwrap();
    println!(
        "{id} N={n} threads={threads}: pool {pool:.0} steps/s, bare physics on {threads} threads at \
         once {bare:.0} steps/s: {:.2}x; {threads} x one thread's bare physics {:.0}: {:.2}x",
        pool / bare,
        threads as f64 * single,
        pool / (threads as f64 * single)
    );
}
