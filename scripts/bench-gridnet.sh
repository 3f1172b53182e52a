#!/usr/bin/env bash
# The gridnet (microRTS' policy), pgae (burn, flex CPU backend) beside PyTorch on the same
# network (benches/peers/gridnet_torch.py: gym-microrts' Agent on 16×16, the same map-sized
# depth as pgae elsewhere), minibatch and machine, alternating, each with THREADS threads:
#   - the PPO minibatch update (forward, masked log-probs and entropy, clipped loss, backward,
#     gradient clipping, Adam): ms per sample;
#   - the inference that picks actions during collection (forward pass, masks applied, one
#     action per cell sampled) for ENVS observations: ms per batch.
# Prints each round, the medians of ROUNDS rounds (env var, default 5: this shared machine's
# timings vary by ±30 % between runs) and the ratios (pgae's time / PyTorch's time), then
# pgae's speed-up from 1 to 2 threads where both were run.
# Usage: bash scripts/bench-gridnet.sh [SIZES] [MINIBATCH] [THREADS] [ENVS]
#   (defaults "16 8" 256 "1 2" 8). PyTorch comes from the CleanRL peer venv
#   (scripts/bench-vs-cleanrl.sh makes it; PGAE_TORCH_PYTHON=python overrides), else a CPU
#   wheel is installed into ~/.cache/pgae/venv-torch-cpu.
set -euo pipefail
cd "$(dirname "$0")/.."
sizes="${1:-16 8}"; mb="${2:-256}"; threads_list="${3:-1 2}"; envs="${4:-8}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
py="${PGAE_TORCH_PYTHON:-${HOME:-/tmp}/.cache/pgae/venv-cleanrl/bin/python}"
if ! "$py" -c "import torch" 2>/dev/null; then
  venv="${HOME:-/tmp}/.cache/pgae/venv-torch-cpu"
  if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
    echo "installing PyTorch (CPU wheel) into $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --index-url https://download.pytorch.org/whl/cpu torch numpy ||
      "$venv/bin/pip" install --quiet torch numpy
  fi
  py="$venv/bin/python"
fi
cargo build --release --quiet --example gridnet_update
bin="$CARGO_TARGET_DIR/release/examples/gridnet_update"
num() { sed -nE "s/.*$1: ([0-9.]+) ms per.*/\1/p"; }
rounds="${ROUNDS:-5}"
median() { printf '%s\n' "$@" | sort -g | sed -n "$(( ($# + 1) / 2 ))p"; }
ratio() { python3 -c "print(f'{$1/$2:.2f}')"; }
declare -A upd inf
for size in $sizes; do
  for threads in $threads_list; do
    export RAYON_NUM_THREADS="$threads" OMP_NUM_THREADS="$threads" MKL_NUM_THREADS="$threads"
    ou=(); tu=(); oi=(); ti=()
    for round in $(seq "$rounds"); do
      o=$("$bin" "$size" "$mb" 5 flex "$envs"); echo "round $round, $threads thread(s): $o" | tr '\n' ' '; echo
      t=$("$py" -c "import torch; torch.set_num_threads($threads); import runpy, sys; sys.argv=['x','$size','$mb','5','$envs']; runpy.run_path('benches/peers/gridnet_torch.py', run_name='__main__')")
      echo "round $round, $threads thread(s): $t" | tr '\n' ' '; echo
      ou+=("$(echo "$o" | num "minibatch $mb")"); tu+=("$(echo "$t" | num "minibatch $mb")")
      oi+=("$(echo "$o" | num "inference $envs envs")"); ti+=("$(echo "$t" | num "inference $envs envs")")
    done
    o=$(median "${ou[@]}"); t=$(median "${tu[@]}"); upd[$size,$threads]=$o
    echo "${size}x${size}, $threads thread(s), update (median of $rounds): pgae $o ms/sample, PyTorch $t ms/sample: pgae takes $(ratio "$o" "$t")× PyTorch's time"
    o=$(median "${oi[@]}"); t=$(median "${ti[@]}"); inf[$size,$threads]=$o
    echo "${size}x${size}, $threads thread(s), inference of $envs envs (median of $rounds): pgae $o ms, PyTorch $t ms: pgae takes $(ratio "$o" "$t")× PyTorch's time"
  done
  if [[ -n "${upd[$size,1]:-}" && -n "${upd[$size,2]:-}" ]]; then
    echo "${size}x${size}: pgae's update from 1 to 2 threads: $(ratio "${upd[$size,1]}" "${upd[$size,2]}")× faster; inference $(ratio "${inf[$size,1]}" "${inf[$size,2]}")×"
  fi
done
