#!/usr/bin/env bash
# microRTS env steps/s: pgae (benches/microrts.rs) beside gym-microrts' own Python env
# (MicroRTSGridModeVecEnv, same jar, map, opponent, env count and steps), in one script, and
# the ratio. Env vars MAP (basesWorkers16x16), BOT (CoacAI), N (24), STEPS (300), ROUNDS (2).
# Sets up the engine, the JVM and the Python reference as the tests do.
set -euo pipefail
cd "$(dirname "$0")/.."
export MAP="${MAP:-basesWorkers16x16}" BOT="${BOT:-CoacAI}" N="${N:-24}" STEPS="${STEPS:-300}"
ROUNDS="${ROUNDS:-2}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export JAVA_HOME="${JAVA_HOME:-/usr/lib/jvm/java-17-openjdk-amd64}"
bash scripts/setup-test-deps.sh
bash scripts/fetch-microrts.sh >/dev/null
V="${PGAE_MICRORTS_VENV:-$HOME/.cache/pgae/venv-microrts}"
if [ ! -x "$V/bin/python" ] || ! "$V/bin/python" -c "import gym_microrts, jpype" 2>/dev/null; then
  python3 -m venv "$V"
  "$V/bin/pip" install --quiet "JPype1==1.8.1" "numpy<3" "gym==0.26.2" pillow
  "$V/bin/pip" install --quiet --no-deps --ignore-requires-python "gym-microrts==0.6.0"
fi
cargo bench --quiet --features microrts --bench microrts --no-run 2>/dev/null
py=$(mktemp)
trap 'rm -f "$py"' EXIT
cat >"$py" <<'PY'
import os, time, glob
import numpy as np
from gym_microrts import microrts_ai
from gym_microrts.envs.vec_env import MicroRTSGridModeVecEnv
import gym_microrts
m, bot, n, steps = os.environ["MAP"], os.environ["BOT"], int(os.environ["N"]), int(os.environ["STEPS"])
root = os.path.join(gym_microrts.__path__[0], "microrts")
path = [p for p in glob.glob(os.path.join(root, "maps", "**", m + ".xml"), recursive=True)][0]
bots = {"CoacAI": microrts_ai.coacAI, "WorkerRush": microrts_ai.workerRushAI, "LightRush": microrts_ai.lightRushAI,
        "RandomBiasedAI": microrts_ai.randomBiasedAI, "PassiveAI": microrts_ai.passiveAI,
        "Tiamat": microrts_ai.tiamat, "MixedBot": microrts_ai.mixedBot, "NaiveMCTS": microrts_ai.naiveMCTSAI}
env = MicroRTSGridModeVecEnv(num_selfplay_envs=0, num_bot_envs=n, max_steps=2000, ai2s=[bots[bot]] * n,
                             map_paths=[os.path.relpath(path, root)], reward_weight=np.array([10.0, 1, 1, 0.2, 1, 4]))
env.reset()
cells = env.height * env.width
a = np.zeros((n, cells, 7), dtype=np.int32)
for _ in range(min(steps, 200)):   # warm-up, as the Rust bench
    env.get_action_mask(); env.step(a)
t0 = time.perf_counter()
for _ in range(steps):
    env.get_action_mask()
    env.step(a)
print("python_microrts_sps_noop %.1f" % (steps * n / (time.perf_counter() - t0)))
env.vec_client.close()
PY
echo "microRTS $MAP vs $BOT, $N envs, $STEPS steps, $ROUNDS rounds alternating; $(getconf _NPROCESSORS_ONLN) cores, $(date -u +%F)"
pg=(); pyv=()
for r in $(seq "$ROUNDS"); do
  out=$(cargo bench --quiet --features microrts --bench microrts 2>/dev/null)
  [ "$r" = 1 ] && echo "$out" | sed -n '/^actions/,/^decoding/p'
  pg+=("$(echo "$out" | awk '/^pgae_microrts_sps_noop/ {print $2}')")
  pyv+=("$("$V/bin/python" -W ignore "$py" 2>/dev/null | awk '/^python_microrts_sps_noop/ {print $2}')")
  echo "round $r: pgae ${pg[-1]} env steps/s, gym-microrts ${pyv[-1]} env steps/s (no-op actions)"
done
python3 - "${pg[*]}" "${pyv[*]}" <<'PY'
import sys, statistics as s
pg = [float(x) for x in sys.argv[1].split()]; py = [float(x) for x in sys.argv[2].split()]
print("median: pgae %.0f, gym-microrts %.0f env steps/s: ratio %.2fx" % (s.median(pg), s.median(py), s.median(pg) / s.median(py)))
PY
