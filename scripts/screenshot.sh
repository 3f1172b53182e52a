#!/usr/bin/env bash
# A PNG of the running app for the README: starts `pgae app` under Xvfb (Mesa's software
# Vulkan/GL), lets it train for a while, and has the app capture its own window
# (ViewportCommand::Screenshot).  Usage: bash scripts/screenshot.sh [out.png] [seconds]
#   PGAE_APP_SETTINGS="env=...&horizon=...": start with these settings (the page's URL hash);
#   PGAE_FEATURES=microrts: build with these cargo features (microRTS needs it);
#   PGAE_SCREENSHOT_CELLS=controls,rollout: open only these cells;
#   PGAE_APP_SWEEP=results/hopper-ablation: open this sweep folder in the Experiments cell.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-assets/screenshot.png}"
secs="${2:-25}"
if ! command -v Xvfb >/dev/null || ! dpkg -s mesa-vulkan-drivers >/dev/null 2>&1; then
  echo "installing Xvfb and Mesa (apt)"
  apt-get install -y --no-install-recommends xvfb mesa-vulkan-drivers libgl1-mesa-dri >/dev/null
fi
cargo build --release ${PGAE_FEATURES:+--features "$PGAE_FEATURES"}
bin="${CARGO_TARGET_DIR:-target}/release/pgae"
display=":$((90 + RANDOM % 9))"
Xvfb "$display" -screen 0 1280x1000x24 -nolisten tcp &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true' EXIT
sleep 1
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
DISPLAY="$display" WINIT_UNIX_BACKEND=x11 PGAE_SCREENSHOT="$out" PGAE_SCREENSHOT_AFTER="$secs" \
  timeout $((secs + 60)) "$bin" app ${PGAE_APP_SETTINGS:+--settings "$PGAE_APP_SETTINGS"} \
  ${PGAE_APP_SWEEP:+--sweep "$PGAE_APP_SWEEP"}
test -s "$out" && echo "wrote $out"
