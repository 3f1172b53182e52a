#!/usr/bin/env bash
# `pgae sweep --jobs 2` against `--jobs 1` on the same grid, in one script (#16: the goal is
# ≥ 1.8× on 2 cores): the grid of SWEEP (default examples/sweeps/cartpole-partial.toml, 12
# CartPole runs of 50k steps) is run into two fresh temporary folders, one after the other,
# and the wall times and their ratio are printed. JOBS (default 2) is the parallel side.
set -euo pipefail
cd "$(dirname "$0")/.."
SWEEP="${SWEEP:-examples/sweeps/cartpole-partial.toml}" JOBS="${JOBS:-2}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --quiet --release
pgae="$CARGO_TARGET_DIR/release/pgae"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
run() { # jobs → seconds
  local t0 t1
  t0=$(date +%s.%N)
  "$pgae" sweep "$SWEEP" --out "$tmp/jobs$1" --jobs "$1" >/dev/null 2>&1
  t1=$(date +%s.%N)
  python3 -c "print(f'{$t1 - $t0:.1f}')"
}
one=$(run 1)
many=$(run "$JOBS")
echo "$SWEEP on $(nproc) cores: --jobs 1 ${one} s, --jobs $JOBS ${many} s, speed-up $(python3 -c "print(f'{$one / $many:.2f}')")×"
