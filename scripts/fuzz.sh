#!/usr/bin/env bash
# The readers' fuzz targets (tests/integration/fuzz.rs) for longer than the test command gives
# them: SECONDS per target (default 600), one target at a time (PGAE_FUZZ_JOBS=2: two at once,
# each on a core of its own). Prints, per target, the cases run, the failures (a failure stops
# its target and names the file holding the input) and cases/s, then "fuzz: N targets, M failed".
#   bash scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
seconds="${1:-600}"
jobs="${PGAE_FUZZ_JOBS:-1}"
features="${PGAE_TEST_FEATURES:-mujoco,microrts}"
[[ "$features" == *mujoco* ]] && bash scripts/fetch-mujoco.sh >/dev/null
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
RUST_BACKTRACE=0 PGAE_FUZZ_SECONDS="$seconds" cargo test --release --features "$features" --test integration fuzz:: \
  -- --nocapture --test-threads "$jobs" 2>&1 | tee "$log" | grep -E "^fuzz |panicked|^test fuzz" || status=$?
# Each target prints one count line, "fuzz NAME: N cases, M failures, R cases/s".
targets=$(grep -c "^fuzz [^ ]*: [0-9]* cases" "$log" || true)
# (With --nocapture a test's "ok" / "FAILED" may land on a later line: count from the summary.)
failed=$(sed -n 's/^test result: .* \([0-9][0-9]*\) failed.*/\1/p' "$log" | head -1)
failed=${failed:-1}
echo "fuzz: $targets targets, $failed failed ($seconds s each, $jobs at a time)"
[ "$failed" -eq 0 ] && [ "$targets" -gt 0 ]
