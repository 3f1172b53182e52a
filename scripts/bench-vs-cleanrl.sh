#!/usr/bin/env bash
# pgae beside CleanRL on the same machine, in one script: `pgae bench --preset cleanrl` and
# CleanRL's own ppo_continuous_action.py (same settings: 1 env, T 2048, 32 minibatches,
# 10 epochs, 64-64 tanh MLPs), alternating, ROUNDS rounds of STEPS env steps each, both on one
# thread for the networks (OMP_NUM_THREADS=1), then the median steps/s of each and the ratio.
# Then the same at the paper's sizes (PAPER=1, the default): `pgae bench --preset paper` with
# ε = T and no NoisyLinear head (so both sides do the same work: PPO on all 32 × 512 samples)
# and the envs on one thread (`--threads off`: CleanRL steps its envs on one thread too),
# beside the same CleanRL script with --num-envs 32 --num-steps 512 --update-epochs 2
# --num-minibatches 32 and the paper's lr 2.5e-4, vf 1, no value clipping, no advantage
# normalization, no annealing (its observation/reward normalization wrappers stay: they cost
# little), PAPER_STEPS (65536: 4 rollouts) each.
# Env vars: ENV (Hopper-v5), STEPS (40960), ROUNDS (2), PAPER (1), PAPER_STEPS (65536).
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
PAPER="${PAPER:-1}" PAPER_STEPS="${PAPER_STEPS:-65536}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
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
pg=(); cr=(); pp=(); cp=()
cleanrl() { # steps seed [extra CleanRL flags...]: prints its last SPS
  local steps=$1 seed=$2; shift 2
  (cd "$work" && "$V/bin/python" -W ignore ppo_continuous_action.py --env-id "$ENV" --total-timesteps "$steps" \
     --cuda False --seed "$seed" "$@" >"$work/cleanrl.log" 2>&1) || { tail -20 "$work/cleanrl.log" >&2; exit 1; }
  grep '^SPS:' "$work/cleanrl.log" | tail -1 | awk '{print $2}'
}
sps() { sed -n 's/.* = \([0-9.]*\) steps\/s.*/\1/p' | head -1; }
for r in $(seq "$ROUNDS"); do
  out=$("$pgae" bench --env "$ENV" --preset cleanrl --steps "$STEPS")
  pg+=("$(echo "$out" | sps)")
  [ "$r" = 1 ] && echo "$out" | sed -n '/^part/,$p'
  cr+=("$(cleanrl "$STEPS" "$r")")
  echo "round $r, CleanRL's settings: pgae ${pg[-1]} steps/s, CleanRL ${cr[-1]} steps/s"
  if [ "$PAPER" = 1 ]; then
    out=$("$pgae" bench --env "$ENV" --preset paper --partial 512 --noisy false --threads off --steps "$PAPER_STEPS")
    pp+=("$(echo "$out" | sps)")
    [ "$r" = 1 ] && echo "$out" | sed -n '/^part/,$p'
    cp+=("$(cleanrl "$PAPER_STEPS" "$r" --num-envs 32 --num-steps 512 --update-epochs 2 --num-minibatches 32 \
      --learning-rate 2.5e-4 --vf-coef 1.0 --clip-vloss False --norm-adv False --anneal-lr False)")
    echo "round $r, the paper's sizes: pgae ${pp[-1]} steps/s, CleanRL ${cp[-1]} steps/s"
  fi
done
python3 - "${pg[*]}" "${cr[*]}" "${pp[*]:-}" "${cp[*]:-}" <<'PY'
import sys, statistics as s
def ratio(name, a, b):
    a = [float(x) for x in a.split()]; b = [float(x) for x in b.split()]
    if a and b:
        print("median, %s: pgae %.0f, CleanRL %.0f steps/s: pgae/CleanRL = %.2fx" % (name, s.median(a), s.median(b), s.median(a) / s.median(b)))
ratio("CleanRL's settings", sys.argv[1], sys.argv[2])
ratio("the paper's sizes", sys.argv[3], sys.argv[4])
PY
