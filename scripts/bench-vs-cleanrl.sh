#!/usr/bin/env bash
# pgae beside CleanRL on the same machine, in one script: `pgae bench --preset cleanrl` and
# CleanRL's own ppo_continuous_action.py (same settings: 1 env, T 2048, 32 minibatches,
# 10 epochs, 64-64 tanh MLPs), alternating, ROUNDS rounds of STEPS env steps each, both on one
# thread for the networks (OMP_NUM_THREADS=1), then the median steps/s of each and the ratio.
# Env vars: ENV (Hopper-v5), STEPS (40960), ROUNDS (2).
#
# The peer comes from PyPI only, into ~/.cache/pgae/venv-cleanrl: torch 2.15.0 (run on the
# CPU), gymnasium 1.4.0, mujoco 3.17.0 (the versions pgae's MuJoCo envs match), tyro,
# tensorboard, and the cleanrl 1.2.0 wheel (--no-deps --ignore-requires-python) for its
# cleanrl/ppo_continuous_action.py. That script was written for Gymnasium 0.28/0.29: it is
# patched at run time (a temp copy; never committed) for one Gymnasium 1.x signature change,
# `TransformObservation(env, f, observation_space)`. Gymnasium 1.x's vector env resets a
# finished episode on the next step (one extra env step per episode, no training sample
# lost): the cost per step is the same.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV="${ENV:-Hopper-v5}" STEPS="${STEPS:-40960}" ROUNDS="${ROUNDS:-2}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${HOME:-/tmp}/.cache/pgae/target}"
V="${PGAE_CLEANRL_VENV:-$HOME/.cache/pgae/venv-cleanrl}"
if ! "$V/bin/python" -c "import torch, gymnasium, mujoco, imageio, tyro, tensorboard, cleanrl" 2>/dev/null; then
  echo "setting up CleanRL in $V (torch 2.15.0 and its CUDA runtime wheels: a few GB)"
  python3 -m venv "$V"
  "$V/bin/pip" install --quiet "torch==2.15.0" "gymnasium==1.4.0" "mujoco==3.17.0" imageio tyro tensorboard
  "$V/bin/pip" install --quiet --no-deps --ignore-requires-python "cleanrl==1.2.0"
fi
bash scripts/fetch-mujoco.sh >/dev/null
cargo build --quiet --release --features mujoco
pgae="$CARGO_TARGET_DIR/release/pgae"
src=$("$V/bin/python" -c "import importlib.util, os; print(os.path.join(list(importlib.util.find_spec('cleanrl').submodule_search_locations)[0], 'ppo_continuous_action.py'))")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed 's/lambda obs: np.clip(obs, -10, 10))/lambda obs: np.clip(obs, -10, 10), env.observation_space)/' "$src" >"$work/ppo_continuous_action.py"
grep -q "env.observation_space)" "$work/ppo_continuous_action.py" || { echo "bench-vs-cleanrl.sh: the Gymnasium 1.x patch did not apply to $src" >&2; exit 1; }
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
echo "$ENV, $STEPS steps per run, $ROUNDS rounds alternating; $(getconf _NPROCESSORS_ONLN) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(date -u '+%F %H:%M UTC')"
echo "pgae $(git rev-parse --short HEAD) (--preset cleanrl); CleanRL 1.2.0 ppo_continuous_action.py, torch $("$V/bin/python" -c 'import torch; print(torch.__version__)') CPU, OMP_NUM_THREADS=1"
pg=(); cr=()
for r in $(seq "$ROUNDS"); do
  out=$("$pgae" bench --env "$ENV" --preset cleanrl --steps "$STEPS")
  pg+=("$(echo "$out" | sed -n 's/.* = \([0-9.]*\) steps\/s.*/\1/p' | head -1)")
  [ "$r" = 1 ] && echo "$out" | sed -n '/^part/,$p'
  (cd "$work" && "$V/bin/python" -W ignore ppo_continuous_action.py --env-id "$ENV" --total-timesteps "$STEPS" \
     --cuda False --seed "$r" >"$work/cleanrl.log" 2>&1) || { tail -20 "$work/cleanrl.log" >&2; exit 1; }
  cr+=("$(grep '^SPS:' "$work/cleanrl.log" | tail -1 | awk '{print $2}')")
  echo "round $r: pgae ${pg[-1]} steps/s, CleanRL ${cr[-1]} steps/s"
done
python3 - "${pg[*]}" "${cr[*]}" <<'PY'
import sys, statistics as s
pg = [float(x) for x in sys.argv[1].split()]; cr = [float(x) for x in sys.argv[2].split()]
print("median: pgae %.0f, CleanRL %.0f steps/s: pgae/CleanRL = %.2fx" % (s.median(pg), s.median(cr), s.median(pg) / s.median(cr)))
PY
