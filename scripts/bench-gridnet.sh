#!/usr/bin/env bash
# The gridnet PPO update (microRTS' policy), pgae (burn, flex CPU backend) beside PyTorch on
# the same network, minibatch and machine, alternating, each with THREADS threads; prints
# ms per sample and the ratio. Usage: bash scripts/bench-gridnet.sh [SIZE] [MINIBATCH] [THREADS]
#   (default 16 256 1). PyTorch comes from the CleanRL peer venv (scripts/bench-vs-cleanrl.sh
#   makes it; PGAE_TORCH_PYTHON=python overrides).
set -euo pipefail
cd "$(dirname "$0")/.."
size="${1:-16}"; mb="${2:-256}"; threads="${3:-1}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${HOME:-/tmp}/.cache/pgae/target}"
py="${PGAE_TORCH_PYTHON:-${HOME:-/tmp}/.cache/pgae/venv-cleanrl/bin/python}"
if ! "$py" -c "import torch" 2>/dev/null; then
  venv="${HOME:-/tmp}/.cache/pgae/venv-torch-cpu"
  echo "installing PyTorch (CPU wheel) into $venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --index-url https://download.pytorch.org/whl/cpu torch numpy ||
    "$venv/bin/pip" install --quiet torch numpy
  py="$venv/bin/python"
fi
cargo build --release --quiet --example gridnet_update
bin="$CARGO_TARGET_DIR/release/examples/gridnet_update"
export RAYON_NUM_THREADS="$threads" OMP_NUM_THREADS="$threads" MKL_NUM_THREADS="$threads"
ours=(); theirs=()
for round in 1 2 3; do
  o=$("$bin" "$size" "$mb" 5); echo "round $round: $o"
  t=$("$py" -c "import torch; torch.set_num_threads($threads); import runpy, sys; sys.argv=['x','$size','$mb','5']; runpy.run_path('benches/peers/gridnet_torch.py', run_name='__main__')")
  echo "round $round: $t"
  ours+=("$(echo "$o" | sed -E 's/.*: ([0-9.]+) ms per sample.*/\1/')")
  theirs+=("$(echo "$t" | sed -E 's/.*: ([0-9.]+) ms per sample.*/\1/')")
done
median() { printf '%s\n' "$@" | sort -g | sed -n 2p; }
o=$(median "${ours[@]}"); t=$(median "${theirs[@]}")
echo "median of 3 rounds: pgae $o ms/sample, PyTorch $t ms/sample: pgae takes $(python3 -c "print(f'{$o/$t:.2f}')")× PyTorch's time"
