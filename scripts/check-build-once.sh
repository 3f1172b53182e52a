#!/usr/bin/env bash
# The README's two commands build once: `bash scripts/test.sh` after `cargo run --release --
# train` must compile no dependency again. Cargo compiles a package again when the features
# it is built with differ, so this compares, package by package, the features that the main
# build resolves (default features, no dev-dependencies) with those of the tests' build
# (the test features and the dev-dependencies). Fast: it reads `cargo tree`, builds nothing.
# Prints "test result: build-once. 1 passed; 0 failed" (or the packages that differ and
# "… 0 passed; 1 failed").
set -euo pipefail
cd "$(dirname "$0")/.."
features="${PGAE_TEST_FEATURES:-mujoco,microrts}"
tree() { cargo tree --prefix none --format '{p} {f}' "$@" | sed 's/ (\*)$//' | sort -u; }
main=$(mktemp); tests=$(mktemp); wheel=$(mktemp)
trap 'rm -f "$main" "$tests" "$wheel"' EXIT
tree -e normal,build >"$main"
tree -e normal,build,dev --features "$features" >"$tests"
# The Python wheel (python/, built by maturin in scripts/test-python.sh) too.
tree -e normal,build -p pgae-python >"$wheel"
# Packages of the main build whose feature sets differ in the tests' build or the wheel's
# (pgae itself is compiled again for the tests anyway: it is the crate under test).
compare() { awk '
  { key = $1 " " $2; f = $0; sub(/^[^ ]+ [^ ]+ ?/, "", f) }
  NR == FNR { main[key] = main[key] "|" f; next }
  key in main { test[key] = test[key] "|" f }
  END { for (k in main) if ((k in test) && main[k] != test[k] && k !~ /^pgae /) print k ":" main[k] " vs" test[k] }
' "$main" "$1"; }
differ=$( (compare "$tests"; compare "$wheel") | sort -u)
# ... and they build into one target folder: every script that builds defaults
# CARGO_TARGET_DIR to the README's ./target (.ci/run alone points all of them at a cache).
other=$(grep -Ho 'CARGO_TARGET_DIR:-[^}]*}' scripts/*.sh | grep -v -e ':CARGO_TARGET_DIR:-$PWD/target}$' -e ':CARGO_TARGET_DIR:-target}$' -e '^scripts/check-build-once.sh:' || true)
if [ -n "$other" ]; then
  differ="$differ
scripts whose target folder is not the main command's ./target (so they would compile every dependency again): $other"
fi
if [ -z "$differ" ]; then
  echo "build-once: the main, the tests' and the wheel's builds agree on every shared dependency's features and build into one target folder"
  echo "test result: build-once. 1 passed; 0 failed"
else
  echo "build-once: these dependencies would be compiled again by the tests or the wheel (main vs their features):"
  echo "$differ"
  echo "fix: switch the same features on in Cargo.toml's unification block"
  echo "test result: build-once. 0 passed; 1 failed"
  exit 1
fi
