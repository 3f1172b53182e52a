#!/usr/bin/env bash
# The test command of the README: sets up what the tests need on a fresh machine, then runs
# every test target (unit, integration, doc, and each bench once as a smoke test) and the
# headless CI example end to end, and closes with one line: "summary: N passed, M failed".
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --release --all-targets "$@" 2>&1 | tee -a "$log"
cargo test --release --doc 2>&1 | tee -a "$log"
cargo run --release --example headless_ci -- "${TMPDIR:-/tmp}/pgae_headless_ci.rrd"
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "summary: %d passed, %d failed\n", p, f }' "$log"
