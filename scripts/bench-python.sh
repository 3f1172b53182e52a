#!/usr/bin/env bash
# The Python package beside its peers, in one script on this machine (never a timed test):
#   1. GAE of a (T = 2048, N = 64) float32 rollout: pgae.truncated_gae against CleanRL's loop
#      (torch), its NumPy transcription, rlox 1.2.0's compute_gae_batched_f32 and TorchRL's
#      generalized_advantage_estimate, alternating rounds, ns per element and each one's time
#      over pgae's (python/bench/bench_gae.py; env T, N, ROUNDS).
#   2. pgae.sb3.BiasCallback's cost as a share of SB3 PPO's time on CartPole-v1
#      (python/bench/bench_probe.py; env STEPS, ROUNDS).
# Uses the venv of scripts/test-python.sh (built there if missing) plus rlox and torchrl.
set -euo pipefail
cd "$(dirname "$0")/.."
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
V="${PGAE_PYTHON_VENV:-$HOME/.cache/pgae/venv-python}"
[ -x "$V/bin/python" ] || { echo "run bash scripts/test-python.sh first (it sets up $V)"; exit 1; }
"$V/bin/python" -c "import rlox, torchrl" 2>/dev/null || "$V/bin/pip" install --quiet "rlox==1.2.0" "torchrl==0.15.0"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$V/bin/maturin" build --quiet --release --manifest-path python/Cargo.toml -o "$work/wheels"
"$V/bin/pip" install --quiet --force-reinstall --no-deps "$work"/wheels/pgae-*.whl
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 RAYON_NUM_THREADS=1
echo "$(getconf _NPROCESSORS_ONLN) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(date -u '+%F %H:%M UTC'), pgae $(git rev-parse --short HEAD)"
(cd "$work" && "$V/bin/python" "$OLDPWD/python/bench/bench_gae.py")
(cd "$work" && "$V/bin/python" "$OLDPWD/python/bench/bench_probe.py")
