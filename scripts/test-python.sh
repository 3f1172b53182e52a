#!/usr/bin/env bash
# The Python package (python/) as a user gets it: the wheel built by maturin (into the shared
# target folder: it reuses the main build's pgae and dependencies, scripts/check-build-once.sh),
# installed into a venv with python/requirements-test.txt and CleanRL 1.2.0's
# ppo_continuous_action.py, then its tests: pytest against the NumPy reference and hypothesis
# properties, the SB3 callback on CartPole-v1, the CleanRL patch on Hopper-v5 (MuJoCo from the
# mujoco wheel), the notebook run top to bottom with nbclient. Prints
# "test result: python. N passed; M failed".
set -euo pipefail
cd "$(dirname "$0")/.."
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
V="${PGAE_PYTHON_VENV:-$HOME/.cache/pgae/venv-python}"
if ! "$V/bin/python" -c "import maturin, numpy, pytest, hypothesis, nbclient, nbformat, ipykernel, matplotlib, torch, stable_baselines3, gymnasium, mujoco, tensorboard, imageio, cleanrl" 2>/dev/null; then
  echo "setting up $V (torch's wheels are a few GB)"
  python3 -m venv "$V"
  "$V/bin/pip" install --quiet --upgrade pip
  "$V/bin/pip" install --quiet -r python/requirements-test.txt
  "$V/bin/pip" install --quiet --no-deps --ignore-requires-python "cleanrl==1.2.0"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$V/bin/maturin" build --quiet --release --manifest-path python/Cargo.toml -o "$work/wheels"
"$V/bin/pip" install --quiet --force-reinstall --no-deps "$work"/wheels/pgae-*.whl
# CleanRL's script as its wheel ships it, with the one Gymnasium 1.x fix that
# scripts/bench-vs-cleanrl.sh makes; the test applies examples/python/cleanrl_partial_gae.patch.
src=$("$V/bin/python" -c "import importlib.util, os; print(os.path.join(list(importlib.util.find_spec('cleanrl').submodule_search_locations)[0], 'ppo_continuous_action.py'))")
sed 's/lambda obs: np.clip(obs, -10, 10))/lambda obs: np.clip(obs, -10, 10), env.observation_space)/' "$src" >"$work/ppo_continuous_action.py"
export PGAE_CLEANRL_SCRIPT="$work/ppo_continuous_action.py" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
# Rerun's own decoder, for the tests that read an .rrd back (the main build's features: no
# dependency is compiled again).
cargo build --release --quiet --example rrd_summary
export PGAE_RRD_SUMMARY="$CARGO_TARGET_DIR/release/examples/rrd_summary"
# (run from python/tests' parent with the installed wheel, not the source folder's pgae/)
log="$work/pytest.log"
status=0
(cd "$work" && "$V/bin/python" -m pytest -q -p no:cacheprovider "$OLDPWD/python/tests" "$@") 2>&1 | tee "$log" || status=$?
# (grep finds nothing where nothing failed: `|| true` under pipefail)
passed=$( (grep -Eo '[0-9]+ passed' "$log" || true) | tail -1 | cut -d' ' -f1)
failed=$( (grep -Eo '[0-9]+ (failed|errors?)' "$log" || true) | awk '{s += $1} END {print s + 0}')
[ "$status" -eq 0 ] || [ "$failed" -gt 0 ] || failed=1
echo "test result: python. ${passed:-0} passed; ${failed} failed"
[ "$failed" -eq 0 ]
