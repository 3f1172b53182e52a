#!/usr/bin/env bash
# PPO in pgae beside rlox 1.2.0 and Stable-Baselines3 2.9.2 with matched settings (8 envs,
# T 128, 4 epochs, minibatch 256, 64-64 tanh MLPs, CleanRL ppo.py's coefficients, which are
# rlox's PPOConfig defaults; one torch thread; pgae's networks on one thread too), on
# CartPole-v1 and Hopper-v5, alternating rounds, with each run's final return printed beside
# its speed (speed is not bought with a broken learner): steps/s = total steps / wall time of
# the whole run (env stepping included). Never a timed test.
# On Hopper-v5 each also runs in its way of using both cores for the envs, networks still on
# one thread: pgae `--threads on` (the default there, `auto`: the envs on a pool of two),
# SB3's SubprocVecEnv (one worker process per env); rlox has no such mode for gymnasium tasks
# (its GymVecEnv is a SyncVectorEnv), so its one run stands for both.
# Env vars: CARTPOLE_STEPS (50000), HOPPER_STEPS (20480), ROUNDS (2), TASKS ("CartPole-v1
# Hopper-v5": either or both; the Hopper ceilings print when Hopper-v5 ran).
# The peers run in the venv of scripts/test-python.sh (torch, SB3, gymnasium, mujoco), plus rlox.
set -euo pipefail
cd "$(dirname "$0")/.."
CARTPOLE_STEPS="${CARTPOLE_STEPS:-50000}" HOPPER_STEPS="${HOPPER_STEPS:-20480}" ROUNDS="${ROUNDS:-2}"
TASKS="${TASKS:-CartPole-v1 Hopper-v5}"
for t in $TASKS; do
  case "$t" in CartPole-v1 | Hopper-v5) ;; *) echo "TASKS: unknown task '$t' (CartPole-v1, Hopper-v5)" >&2; exit 2 ;; esac
done
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
V="${PGAE_PYTHON_VENV:-$HOME/.cache/pgae/venv-python}"
[ -x "$V/bin/python" ] || bash scripts/test-python.sh >/dev/null
"$V/bin/python" -c "import rlox" 2>/dev/null || "$V/bin/pip" install --quiet "rlox==1.2.0"
bash scripts/fetch-mujoco.sh >/dev/null
cargo build --quiet --release --features mujoco
cargo build --quiet --release --features mujoco --example pool_rates
pgae="$CARGO_TARGET_DIR/release/pgae"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "$(getconf _NPROCESSORS_ONLN) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(date -u '+%F %H:%M UTC'), pgae $(git rev-parse --short HEAD), rlox 1.2.0, SB3 2.9.2, torch $("$V/bin/python" -c 'import torch; print(torch.__version__)') CPU"
pgae_run() { # env steps seed [threads] → "X steps/s, final return Y"
  local out="$work/pgae-$1-$3" threads="${4:-off}"
  rm -rf "$out"
  /usr/bin/time -f "%e" -o "$work/time" "$pgae" train --env "$1" --total-steps "$2" --seed "$3" --out "$out" --quiet \
    --num-envs 8 --horizon 128 --partial T --update-epochs 4 --minibatch-size 256 --learning-rate 2.5e-4 --anneal-lr true \
    --clip-coef 0.2 --vf-coef 0.5 --ent-coef 0.01 --max-grad-norm 0.5 --gamma 0.99 --gae-lambda 0.95 --norm-adv true \
    --clip-vloss true --norm-obs false --norm-reward false --hidden 64 --layers 2 --threads "$threads" >/dev/null 2>&1
  local wall steps ret
  wall=$(cat "$work/time")
  steps=$(sed -n 's/.*"total_steps": *\([0-9]*\).*/\1/p' "$out/summary.json")
  ret=$(sed -n 's/.*"mean_return_last20": *\([-0-9.e]*\).*/\1/p' "$out/summary.json")
  awk -v s="$steps" -v w="$wall" -v r="$ret" 'BEGIN {printf "%.0f steps/s, final return %.1f\n", s / w, r}'
}
for env in $TASKS; do
  if [ "$env" = Hopper-v5 ]; then steps=$HOPPER_STEPS; else steps=$CARTPOLE_STEPS; fi
  for r in $(seq "$ROUNDS"); do
    echo "$env round $r ($steps steps, seed $r):"
    echo "  pgae $env: $(pgae_run "$env" "$steps" "$r")"
    echo "  $("$V/bin/python" -W ignore scripts/bench-vs-rlox.py rlox "$env" "$steps" "$r" 2>/dev/null | tail -1)"
    echo "  $("$V/bin/python" -W ignore scripts/bench-vs-rlox.py sb3 "$env" "$steps" "$r" 2>/dev/null | tail -1)"
    if [ "$env" = Hopper-v5 ]; then
      echo "  pgae $env --threads on: $(pgae_run "$env" "$steps" "$r" on)"
      echo "  $("$V/bin/python" -W ignore scripts/bench-vs-rlox.py sb3-subproc "$env" "$steps" "$r" 2>/dev/null | tail -1)"
    fi
  done
done
# The ceiling on Hopper: with the envs on one thread no PPO steps faster than bare physics.
case " $TASKS " in *" Hopper-v5 "*) ;; *) exit 0 ;; esac
"$CARGO_TARGET_DIR/release/examples/pool_rates" Hopper-v5 8 1 3 |
  sed -E 's/.*1 x one thread.s bare physics ([0-9]+).*/Hopper-v5 ceiling: bare mj_step x frame_skip on one thread, \1 steps\/s (no PPO with its envs on one thread steps faster; divide by the peers'"'"' steps\/s above for the largest ratio possible)/'
"$CARGO_TARGET_DIR/release/examples/pool_rates" Hopper-v5 8 2 3 |
  sed -E 's/.*bare physics on 2 threads at once ([0-9]+) steps.*/Hopper-v5 ceiling with the envs on both cores: bare mj_step x frame_skip on 2 threads at once, \1 steps\/s/'
