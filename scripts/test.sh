#!/usr/bin/env bash
# The test command of the README: sets up what the tests need on a fresh machine (MuJoCo
# 3.17.0 into vendor/mujoco), then runs every test target with every feature (unit,
# integration, doc, and each bench once as a smoke test) and the headless CI example end to
# end, and closes with one line: "summary: N passed, M failed".
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/fetch-mujoco.sh
features="${PGAE_TEST_FEATURES:-mujoco}"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --release --features "$features" --all-targets "$@" 2>&1 | tee -a "$log"
cargo test --release --features "$features" --doc 2>&1 | tee -a "$log"
cargo run --release --features "$features" --example headless_ci -- "${TMPDIR:-/tmp}/pgae_headless_ci.rrd"
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "summary: %d passed, %d failed\n", p, f }' "$log"
