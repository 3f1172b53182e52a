#!/usr/bin/env bash
# pgae's vectorized MuJoCo env beside EnvPool 1.2.5 on the same machine, in one script:
# random actions, N ∈ {8, 32} envs, 1 and 2 threads, EnvPool in sync and async mode
# (scripts/bench-vs-envpool.py) and pgae's VecEnv (examples/step_envs.rs: 1 thread =
# sequential on the calling thread, 2 = rayon's pool), alternating, ROUNDS rounds, then the
# median steps/s of each and pgae's over EnvPool's better mode. Never a timed test.
# Env vars: ENVS ("Hopper-v5 Ant-v5"), STEPS (100000), ROUNDS (3).
# EnvPool comes from PyPI into ~/.cache/pgae/venv-envpool.
set -euo pipefail
cd "$(dirname "$0")/.."
ENVS="${ENVS:-Hopper-v5 Ant-v5}" STEPS="${STEPS:-100000}" ROUNDS="${ROUNDS:-3}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
V="${PGAE_ENVPOOL_VENV:-$HOME/.cache/pgae/venv-envpool}"
if ! "$V/bin/python" -c "import envpool" 2>/dev/null; then
  python3 -m venv "$V"
  "$V/bin/pip" install --quiet "envpool==1.2.5" numpy
fi
bash scripts/fetch-mujoco.sh >/dev/null
cargo build --quiet --release --features mujoco --example step_envs
pg="$CARGO_TARGET_DIR/release/examples/step_envs"
median() { tr ' ' '\n' | grep . | sort -n | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
num() { sed -n 's/.*: \([0-9]*\) steps\/s/\1/p'; }
echo "$(getconf _NPROCESSORS_ONLN) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(date -u '+%F %H:%M UTC'), pgae $(git rev-parse --short HEAD), envpool $("$V/bin/python" -c 'import envpool; print(envpool.__version__)'), $STEPS steps per run, $ROUNDS rounds"
printf '%-10s %3s %3s %12s %12s %12s %8s\n' env N thr pgae envpool-sync envpool-async "pgae/best"
for env in $ENVS; do
  for n in 8 32; do
    for k in 1 2; do
      p=() s=() a=()
      for _ in $(seq "$ROUNDS"); do
        p+=("$(RAYON_NUM_THREADS=$k "$pg" "$env" "$n" "$k" "$STEPS" | num)")
        out=$(OMP_NUM_THREADS=1 "$V/bin/python" scripts/bench-vs-envpool.py "$env" "$n" "$k" "$STEPS")
        s+=("$(echo "$out" | grep sync | grep -v async | num)")
        a+=("$(echo "$out" | grep async | num)")
      done
      mp=$(echo "${p[*]}" | median) ms=$(echo "${s[*]}" | median) ma=$(echo "${a[*]}" | median)
      best=$(( ms > ma ? ms : ma ))
      printf '%-10s %3s %3s %12s %12s %12s %8s\n' "$env" "$n" "$k" "$mp" "$ms" "$ma" "$(awk -v a="$mp" -v b="$best" 'BEGIN {printf "%.2f", a / b}')"
    done
  done
done
