#!/usr/bin/env bash
# A whole microRTS training step, pgae beside a PyTorch trainer on gym-microrts, on this machine
# in one script (#26 part 4). Measures, alternating where the sub-scripts do:
#   - the env: pgae's microRTS env vs gym-microrts' MicroRTSGridModeVecEnv (scripts/bench-microrts.sh,
#     basesWorkers8x8 vs WorkerRush, 8 envs);
#   - the networks: pgae's gridnet vs PyTorch's, update per sample and inference of 8 envs
#     (scripts/bench-gridnet.sh 8, minibatch 256, THREADS threads each);
#   - pgae's real training step (`pgae bench --preset microrts`, N 8, T 512).
# Then composes an estimate of one env step's cost for each side, env + inference / 8 + epochs ×
# update per sample (the preset's 4 epochs; every sample is trained on 4 times), and prints
# pgae's estimate beside its measured step, and the ratio of the two estimates. The composition
# ignores GAE, the masks' copies and Python's own loop around a PyTorch trainer (which would
# only slow that side), and times the update at minibatch 256 (the preset's is 1024).
# Env vars: THREADS (2: the 2-core training setting), PGAE_TORCH_PYTHON (as bench-gridnet.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${THREADS:-2}"
# The README's target folder (the one `cargo run --release -- train` fills) unless told otherwise.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export JAVA_HOME="${JAVA_HOME:-/usr/lib/jvm/java-17-openjdk-amd64}"
envs=$(MAP=basesWorkers8x8 BOT=WorkerRush N=8 STEPS=300 ROUNDS=2 bash scripts/bench-microrts.sh | tee >(cat >&2) | sed -nE 's/^median: pgae ([0-9.]+), gym-microrts ([0-9.]+) env.*/\1 \2/p')
nets=$(bash scripts/bench-gridnet.sh 8 256 "$threads" 8 | tee >(cat >&2))
upd=$(echo "$nets" | sed -nE 's/.*update \(median of 3\): pgae ([0-9.]+) ms\/sample, PyTorch ([0-9.]+) ms\/sample.*/\1 \2/p')
inf=$(echo "$nets" | sed -nE 's/.*inference of 8 envs \(median of 3\): pgae ([0-9.]+) ms, PyTorch ([0-9.]+) ms.*/\1 \2/p')
cargo build --release --quiet --features microrts
bench=$(RAYON_NUM_THREADS="$threads" "$CARGO_TARGET_DIR/release/pgae" bench --env MicroRTS-basesWorkers8x8-vs-WorkerRush \
  --preset microrts --num-envs 8 --horizon 512 --steps 8192 | tee >(cat >&2))
sps=$(echo "$bench" | sed -nE 's/.* = ([0-9.]+) steps\/s.*/\1/p' | head -1)
python3 - $envs $upd $inf "$sps" <<'PY'
import sys
pe, qe, pu, qu, pi, qi, sps = map(float, sys.argv[1:8])
epochs = 4
p = 1000 / pe + pi / 8 + epochs * pu
q = 1000 / qe + qi / 8 + epochs * qu
print(f"per env step, ms: env pgae {1000/pe:.3f} / gym-microrts {1000/qe:.3f}; inference pgae {pi/8:.3f} / PyTorch {qi/8:.3f}; "
      f"update ({epochs} epochs) pgae {epochs*pu:.3f} / PyTorch {epochs*qu:.3f}")
print(f"composed estimate: pgae {p:.3f} ms ({1000/p:.0f} steps/s), PyTorch on gym-microrts {q:.3f} ms ({1000/q:.0f} steps/s): "
      f"pgae takes {p/q:.2f}x its time")
print(f"pgae measured (pgae bench): {1000/sps:.3f} ms per env step ({sps:.0f} steps/s), {1000/sps/p:.2f}x its own estimate")
PY
