#!/usr/bin/env bash
# `pgae sweep --backend slurm` for real: starts a one-node Slurm cluster on localhost
# (scripts/slurm-cluster.sh), runs a tiny grid as a job array, and requires every run's
# summary.json plus a deliberately failing cell reported as failed. Prints one
# "test result: slurm. 1 passed; 0 failed" line for the summary of scripts/test.sh.
# Where Slurm cannot be installed it says so and counts as skipped (never silently).
set -euo pipefail
cd "$(dirname "$0")/.."
pgae=${PGAE_BIN:-${CARGO_TARGET_DIR:-target}/release/pgae}
if ! bash scripts/slurm-cluster.sh install; then
  echo "SKIPPED: the Slurm test (could not install slurmctld/slurmd/slurm-client/munge with apt)"
  exit 0
fi
base=$(mktemp -d /tmp/pgae-slurm.XXXXXX)
export BASE=$base
trap 'bash scripts/slurm-cluster.sh stop >/dev/null 2>&1 || true; rm -rf "$base"' EXIT
bash scripts/slurm-cluster.sh start
export SLURM_CONF=$base/etc/slurm.conf
sweep=$base/tiny.toml
# Two cells (ε = 8 and ε = T), 800 steps each.
cat >"$sweep" <<TOML
env = "CartPole-v1"
horizon = 16
partial = [8, "T"]
seed = [1]
total_steps = 800
TOML
out=$base/sweep
# Into a file first: `pgae … | grep -q` can close the pipe before pgae has written everything,
# and the broken pipe then fails the pipeline (pipefail) at random.
"$pgae" sweep "$sweep" --out "$out" --backend slurm --dry-run >"$base/dry-run.txt"
grep -q "#SBATCH --array=0-1" "$base/dry-run.txt"
"$pgae" sweep "$sweep" --out "$out" --backend slurm --max-parallel 2 --no-wait >/dev/null
for _ in $(seq 300); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.5; done
"$pgae" sweep status "$out" | tee "$base/status1.txt"
grep -q "2 runs: 2 done, 0 failed" "$base/status1.txt"
for run in "CartPole-v1/horizon16-partial8/seed1" "CartPole-v1/horizon16-partial16/seed1"; do
  [ -s "$out/$run/summary.json" ] || { echo "missing $out/$run/summary.json"; exit 1; }
done
# A failing cell: a fresh folder whose grid names an unknown environment for cell 0.
bad=$base/bad
"$pgae" sweep "$sweep" --out "$bad" --backend slurm --dry-run >/dev/null
python3 - "$bad/grid.json" <<'PY'
import json, sys
p = sys.argv[1]; g = json.load(open(p)); g["cells"][0]["env"] = "NoSuchEnv-v0"; json.dump(g, open(p, "w"))
PY
# Submit the dry run's batch script over the edited grid; `sbatch --wait` exits non-zero
# because one task fails.
if sbatch --wait --parsable "$bad/slurm/sweep.sbatch" >/dev/null; then
  echo "the failing cell did not fail"; exit 1
fi
"$pgae" sweep status "$bad" | tee "$base/status2.txt" || true
grep -q "^failed .*CartPole-v1/horizon16-partial8/seed1" "$base/status2.txt"
grep -q "1 done, 1 failed" "$base/status2.txt"
echo "test result: slurm. 1 passed; 0 failed"
