#!/usr/bin/env bash
# A PNG of a pgae recording in Rerun's own web viewer, as a user sees it: records a short run
# to an .rrd file, serves it with the viewer from the pip package rerun-sdk==0.36.3 (bound to
# 127.0.0.1), and has headless chromium (playwright-core, as the web test) take the picture.
# Usage: bash scripts/screenshot-rerun.sh [out.png] [ENV] [extra `pgae train` flags...]
#   default: assets/rerun.png, CartPole-v1 for 60 000 steps with T = 256, ε = 64.
#   PGAE_RRD=FILE shows that recording instead of training one (e.g. a sweep's report.rrd).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-assets/rerun.png}"
env_id="${2:-CartPole-v1}"
shift $(( $# > 2 ? 2 : $# ))
extra=("$@")
[ ${#extra[@]} -eq 0 ] && extra=(--total-steps 60000 --horizon 256 --partial 64)
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
venv="${PGAE_RERUN_VENV:-${HOME:-/tmp}/.cache/pgae/venv-rerun}"
if [ ! -x "$venv/bin/rerun" ]; then
  echo "installing the Rerun viewer (pip rerun-sdk==0.36.3 into $venv)"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "rerun-sdk==0.36.3"
fi
if [ ! -x /usr/bin/chromium ]; then
  echo "installing chromium (apt)"
  apt-get install -y --no-install-recommends chromium >/dev/null
fi
(cd web/test && npm ci --no-audit --no-fund --silent)
tmp="$(mktemp -d)"
# The pip `rerun` entry point runs the viewer binary as a child: the viewer gets a process
# group of its own (setsid) and the whole group is stopped on exit.
trap 'if [ -n "${viewer:-}" ]; then kill -- -"$viewer" 2>/dev/null || kill "$viewer" 2>/dev/null; fi; rm -rf "$tmp"' EXIT
if [ -n "${PGAE_RRD:-}" ]; then
  cp "$PGAE_RRD" "$tmp/run.rrd"
else
  cargo build --release --quiet ${PGAE_FEATURES:+--features "$PGAE_FEATURES"}
  "$CARGO_TARGET_DIR/release/pgae" train --env "$env_id" --out "$tmp/run" --quiet \
    --rerun "save=$tmp/run.rrd" "${extra[@]}"
fi
web=$((9100 + RANDOM % 800)); grpc=$((web + 1000))
setsid "$venv/bin/rerun" --serve-web --bind 127.0.0.1 --web-viewer-port "$web" --port "$grpc" \
  "$tmp/run.rrd" >"$tmp/viewer.log" 2>&1 &
viewer=$!
for _ in $(seq 50); do
  curl -sf "http://127.0.0.1:$web/" >/dev/null && break
  sleep 0.2
done
url="http://127.0.0.1:$web/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A$grpc%2Fproxy"
mkdir -p "$(dirname "$out")"
node web/test/rerun-shot.mjs "$url" "$out" "${PGAE_SHOT_SECONDS:-45}"
