#!/usr/bin/env bash
# Regenerates tests/golden/microrts.json with gym-microrts' own Python env (reference data;
# the product never needs Python). Sets up ~/.cache/pgae/venv-microrts from PyPI: JPype1,
# numpy, gym 0.26.2 (gym-microrts 0.6.0 declares gym 0.21, which no longer installs on
# Python 3.11; 0.26.2 serves its vec_env.py unchanged) and the gym-microrts 0.6.0 sdist with
# --no-deps --ignore-requires-python. Needs the JVM (scripts/setup-test-deps.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
V="${PGAE_MICRORTS_VENV:-$HOME/.cache/pgae/venv-microrts}"
if [ ! -x "$V/bin/python" ] || ! "$V/bin/python" -c "import gym_microrts, jpype" 2>/dev/null; then
  python3 -m venv "$V"
  "$V/bin/pip" install --quiet "JPype1==1.8.1" "numpy<3" "gym==0.26.2" pillow
  "$V/bin/pip" install --quiet --no-deps --ignore-requires-python "gym-microrts==0.6.0"
fi
export JAVA_HOME="${JAVA_HOME:-/usr/lib/jvm/java-17-openjdk-amd64}"
"$V/bin/python" -W ignore tests/golden/gen_microrts.py "${1:-tests/golden/microrts.json}"
