#!/usr/bin/env bash
# Builds the browser version of the notebook into web/dist/ (index.html, pgae.js,
# pgae_bg.wasm). Installs what it needs from the registries only: the wasm32 target through
# rustup and wasm-bindgen-cli at exactly the version of the wasm-bindgen crate in Cargo.lock
# (cached in ~/.cache/pgae/tools, outside the clone), and binaryen's wasm-opt from npm
# (binaryen@132.0.0). The size comes from the `web` profile (opt-level z, one codegen unit),
# from what Cargo.toml leaves out on wasm32 (rayon, ron, the emoji fonts), from dropping the
# name section (function names in panic traces) and from `wasm-opt -Oz`, told which wasm
# features rustc emits (without them binaryen's MVP defaults gave a page that never started).
# PGAE_WASM_OPT=0 skips wasm-opt.
set -euo pipefail
cd "$(dirname "$0")/.."
tools="${PGAE_TOOLS_DIR:-${HOME:-/tmp}/.cache/pgae/tools}"
target_dir="${CARGO_TARGET_DIR:-target}"
rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown
ver=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/"/, "", $3); print $3 }' Cargo.lock)
[ -n "$ver" ] || { echo "build-web.sh: no wasm-bindgen in Cargo.lock" >&2; exit 1; }
if ! "$tools/bin/wasm-bindgen" --version 2>/dev/null | grep -q " $ver\$"; then
  echo "installing wasm-bindgen-cli $ver into $tools (once; a few minutes)"
  # --locked first; its lock file can name a yanked crate, then let cargo resolve afresh.
  cargo install --locked --quiet wasm-bindgen-cli --version "$ver" --root "$tools" ||
    cargo install --quiet wasm-bindgen-cli --version "$ver" --root "$tools"
fi
cargo build --profile web --target wasm32-unknown-unknown --bin pgae-web \
  --no-default-features --features app,rrd
rm -rf web/dist && mkdir -p web/dist
"$tools/bin/wasm-bindgen" --target web --no-typescript --remove-name-section --out-dir web/dist --out-name pgae \
  "$target_dir/wasm32-unknown-unknown/web/pgae-web.wasm"
if [ "${PGAE_WASM_OPT:-1}" != 0 ]; then
  bny="$tools/binaryen-132.0.0"
  if [ ! -x "$bny/node_modules/.bin/wasm-opt" ]; then
    echo "installing binaryen 132.0.0 (wasm-opt) from npm into $bny (once)"
    npm install --prefix "$bny" --no-audit --no-fund --silent binaryen@132.0.0
  fi
  before=$(stat -c %s web/dist/pgae_bg.wasm)
  # -Oz twice: the second pass finds another 9 KiB (6 290 677 → 6 281 631 bytes on 2026-12-18,
  # as much as --converge, in two thirds of its time), margin under test-web.sh's budget.
  "$bny/node_modules/.bin/wasm-opt" -Oz -Oz --enable-bulk-memory --enable-nontrapping-float-to-int \
    --enable-sign-ext --enable-mutable-globals --enable-reference-types --enable-multivalue \
    --enable-simd web/dist/pgae_bg.wasm -o web/dist/pgae_bg.opt.wasm
  mv web/dist/pgae_bg.opt.wasm web/dist/pgae_bg.wasm
  echo "wasm-opt -Oz -Oz: $((before / 1024)) KiB -> $(($(stat -c %s web/dist/pgae_bg.wasm) / 1024)) KiB"
fi
cp web/index.html web/dist/
raw=$(stat -c %s web/dist/pgae_bg.wasm)
gz=$(gzip -9 -c web/dist/pgae_bg.wasm | wc -c)
echo "web/dist: pgae_bg.wasm $((raw / 1024)) KiB, gzipped $((gz / 1024)) KiB"
