#!/usr/bin/env bash
# Peak resident memory of one training run at two budgets, in one script (#16: it must stay
# flat as steps grow: metrics history, event queues, the bias tracker are all bounded). Trains
# ENV (default Hopper-v5, feature mujoco) with PRESET (default paper) for SHORT and LONG steps
# (100k and 1M) into temporary run folders, with the default sinks (metrics.csv, checkpoint),
# and prints each run's peak RSS (GNU time's "Maximum resident set size") and the ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV="${ENV:-Hopper-v5}" PRESET="${PRESET:-paper}" SHORT="${SHORT:-100000}" LONG="${LONG:-1000000}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
features=""
case "$ENV" in Hopper*|Walker*|HalfCheetah*|Ant*) bash scripts/fetch-mujoco.sh >/dev/null; features="--features mujoco" ;; esac
cargo build --quiet --release $features
pgae="$CARGO_TARGET_DIR/release/pgae"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rss() { # steps → peak RSS in KiB
  /usr/bin/time -f "%M" -o "$tmp/rss$1" "$pgae" train --env "$ENV" --preset "$PRESET" \
    --total-steps "$1" --out "$tmp/run$1" >"$tmp/log$1" 2>&1 || { cat "$tmp/log$1" >&2; exit 1; }
  grep -q '"complete": true' "$tmp/run$1/summary.json" || { echo "the $1-step run did not finish" >&2; exit 1; }
  cat "$tmp/rss$1"
}
a=$(rss "$SHORT") || exit 1
b=$(rss "$LONG") || exit 1
echo "$ENV --preset $PRESET: peak RSS $((a / 1024)) MiB at $SHORT steps, $((b / 1024)) MiB at $LONG steps, ratio $(python3 -c "print(f'{$b / $a:.3f}')")"
