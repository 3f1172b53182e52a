#!/usr/bin/env bash
# Serves web/dist on http://127.0.0.1:${1:-8765}/ (build it first: bash scripts/build-web.sh).
set -euo pipefail
cd "$(dirname "$0")/../web/dist"
exec python3 -m http.server "${1:-8765}" --bind 127.0.0.1
