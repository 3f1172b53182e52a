#!/usr/bin/env bash
# The browser test: builds web/dist, serves it on 127.0.0.1, loads it in headless Debian
# chromium (installed with apt if absent) through playwright-core (npm, pinned in
# web/test/package-lock.json), waits real seconds and checks that the canvas renders, that
# training progresses and that the URL hash round-trips. Usage: bash scripts/test-web.sh [secs]
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-20}"
if [ ! -x /usr/bin/chromium ]; then
  echo "installing chromium (apt)"
  apt-get update -qq >/dev/null 2>&1 || true
  apt-get install -y --no-install-recommends chromium >/dev/null
fi
bash scripts/build-web.sh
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
node web/test/check.mjs "http://127.0.0.1:$port/" "$secs" "${TMPDIR:-/tmp}/pgae-web.png"
