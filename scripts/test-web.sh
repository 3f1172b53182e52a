#!/usr/bin/env bash
# The browser test: builds web/dist, serves it on 127.0.0.1, loads it in headless Debian
# chromium (installed with apt if absent) through playwright-core (npm, pinned in
# web/test/package-lock.json), waits real seconds and checks that the canvas renders, that
# training progresses, that the URL hash round-trips, and that "Download .rrd" saves a
# recording that Rerun's decoder reads (examples/rrd_summary.rs). Usage: bash scripts/test-web.sh [secs]
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-20}"
if [ ! -x /usr/bin/chromium ]; then
  echo "installing chromium (apt)"
  apt-get update -qq >/dev/null 2>&1 || true
  apt-get install -y --no-install-recommends chromium >/dev/null
fi
bash scripts/build-web.sh
# The size budget: the page's wasm under 6.25 MiB (6 553 600 bytes). It was 6 MiB (6 260 427
# measured on 2026-12-15 after wasm-opt, 6 281 631 on 2026-12-18 with two -Oz passes, 6 287 957
# on 2026-12-23); on 2026-12-24 the guided lesson (seven steps of text), the typeset equations
# (src/app/math.rs) and the bootstrap switch made it 6 317 170 (+29 KiB, 2.2 MiB gzipped): the
# page is the teaching demo, so the budget moved by 256 KiB, the room for the rest of the
# lesson (#45: the side-by-side run). PGAE_WASM_BUDGET overrides it for experiments.
size=$(stat -c %s web/dist/pgae_bg.wasm)
budget="${PGAE_WASM_BUDGET:-6553600}"
if [ "$size" -ge "$budget" ]; then
  echo "web check FAILED: web/dist/pgae_bg.wasm is $size bytes, over the budget of $budget bytes"
  exit 1
fi
(cd web/test && npm ci --no-audit --no-fund --silent)
port=$((18000 + RANDOM % 2000))
python3 -m http.server "$port" --bind 127.0.0.1 --directory web/dist >/dev/null 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 50); do
  python3 - "$port" <<'PY' && break
import socket, sys
s = socket.socket(); s.settimeout(0.2)
sys.exit(0 if s.connect_ex(("127.0.0.1", int(sys.argv[1]))) == 0 else 1)
PY
  sleep 0.1
done
rrd="${TMPDIR:-/tmp}/pgae-web-download.rrd"
rm -f "$rrd"
node web/test/check.mjs "http://127.0.0.1:$port/" "$secs" "${TMPDIR:-/tmp}/pgae-web.png" "$rrd"
# The downloaded recording, decoded by Rerun's own decoder, holds the run.
summary="$rrd.txt"
if ! cargo run --quiet --release --features "${PGAE_TEST_FEATURES:-rrd}" --example rrd_summary -- "$rrd" \
  --require /advantage/truncated,/advantage/full,/bias/B_t,/bias/profile/recent/measured,/train/policy_loss,/episode/return,/params/partial,/rollout/cart --require-blueprint \
  >"$summary" 2>&1; then
  cat "$summary"
  echo "web check FAILED: the downloaded .rrd"
  exit 1
fi
head -12 "$summary"
echo "downloaded .rrd check passed"
