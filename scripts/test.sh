#!/usr/bin/env bash
# The test command of the README: sets up what the tests need on a fresh machine, then runs
# every test target (unit, integration, doc, and each bench once as a smoke test), then the
# headless CI example end to end.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --all-targets "$@"
cargo test --release --doc
cargo run --release --example headless_ci -- "${TMPDIR:-/tmp}/pgae_headless_ci.rrd"
