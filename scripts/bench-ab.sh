#!/usr/bin/env bash
# Two pgae binaries side by side on the same `pgae bench` runs, alternating (A B A B …), so a
# refactor or an optimisation is measured against its baseline in one script:
#   bash scripts/bench-ab.sh OLD_BINARY NEW_BINARY [ROUNDS]
# Runs each binary ROUNDS times (default 3) per setting and prints the median steps/s of each
# and the ratio NEW/OLD. Settings: CartPole-v1 with its defaults (the update dominates), and,
# when both binaries have the mujoco feature, Hopper-v5 with --preset paper (the env pool).
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
sps() { "$@" | sed -n 's/.* = \([0-9]*\) steps\/s .*/\1/p' | head -1; }
median() { tr ' ' '\n' | sort -n | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
settings=("--env CartPole-v1 --steps 50000")
# (`grep -c`, not `grep -q`: an early exit of grep would fail the pipe under pipefail)
if [ "$("$old" envs 2>/dev/null | grep -c Hopper-v5)" -gt 0 ] && [ "$("$new" envs 2>/dev/null | grep -c Hopper-v5)" -gt 0 ]; then
  settings+=("--env Hopper-v5 --preset paper --steps 65536")
fi
for s in "${settings[@]}"; do
  a=() b=()
  for _ in $(seq "$rounds"); do
    # shellcheck disable=SC2086
    a+=("$(sps "$old" bench $s)")
    # shellcheck disable=SC2086
    b+=("$(sps "$new" bench $s)")
  done
  ma=$(echo "${a[*]}" | median) mb=$(echo "${b[*]}" | median)
  echo "pgae bench $s: old ${a[*]} | new ${b[*]} steps/s; medians $ma vs $mb: new/old = $(awk -v a="$ma" -v b="$mb" 'BEGIN {printf "%.3f", b / a}')"
done
