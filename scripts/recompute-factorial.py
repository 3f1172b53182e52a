"""The #46 factorial study's 20 declared comparisons recomputed independently of pgae: from the
run folders' own summary.json files (mean_return_last20 = the study's `final_return`), with
SciPy's paired t-test and statsmodels' Holm correction. Prints one row per comparison (mean
difference, its 95 % t interval, p, Holm-adjusted p) and the seeds each used.

    python3 -m venv /tmp/sv && /tmp/sv/bin/pip install scipy statsmodels
    /tmp/sv/bin/python scripts/recompute-factorial.py results/mujoco-bootstrap-factorial
"""

import json
import sys
from pathlib import Path

import numpy as np
from scipy import stats
from statsmodels.stats.multitest import multipletests

root = Path(sys.argv[1] if len(sys.argv) > 1 else "results/mujoco-bootstrap-factorial")
TASKS = ["Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5"]
ARM = {
    "plain512": "plain512-horizon512-partial512",
    "partial256": "partial256-horizon512-partial256",
    "plain256": "plain256-horizon256-partial256",
}


def finals(task, arm, boot):
    out = {}
    for d in sorted((root / task / f"{ARM[arm]}-bootstrap{boot}").glob("seed*")):
        f = d / "summary.json"
        if not f.exists():
            continue
        s = json.loads(f.read_text())
        if s.get("complete"):
            out[int(d.name[4:])] = s["mean_return_last20"]
    return out


def paired(diffs):
    d = np.asarray(diffs, float)
    n = len(d)
    m = d.mean()
    t = stats.ttest_1samp(d, 0.0)  # = ttest_rel of the two arms' seed-matched values
    half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / np.sqrt(n)
    return m, m - half, m + half, t.pvalue, n


rows = []
for task in TASKS:
    for arm, base in [("partial256", "plain512"), ("partial256", "plain256")]:
        for boot in ["zero", "value"]:
            a, b = finals(task, arm, boot), finals(task, base, boot)
            seeds = sorted(set(a) & set(b))
            if len(seeds) < 2:
                continue
            # Cross-checked against scipy's ttest_rel on the two columns.
            p_rel = stats.ttest_rel([a[s] for s in seeds], [b[s] for s in seeds]).pvalue
            r = paired([a[s] - b[s] for s in seeds])
            assert abs(r[3] - p_rel) < 1e-12
            rows.append((task, f"{arm} − {base} | {boot}", *r))
    z1, z0 = finals(task, "partial256", "zero"), finals(task, "plain512", "zero")
    v1, v0 = finals(task, "partial256", "value"), finals(task, "plain512", "value")
    seeds = sorted(set(z1) & set(z0) & set(v1) & set(v0))
    if len(seeds) >= 2:
        d = [(z1[s] - z0[s]) - (v1[s] - v0[s]) for s in seeds]
        rows.append((task, "interaction (partial256 − plain512): zero − value", *paired(d)))

holm = multipletests([r[5] for r in rows], method="holm")[1] if rows else []
print(f"{len(rows)} comparisons (declared: 20)")
print("| task | comparison | mean diff | 95 % CI | p | Holm p | seeds |")
print("|---|---|---:|---|---:|---:|---:|")
for r, h in zip(rows, holm):
    task, what, m, lo, hi, p, n = r
    print(f"| {task} | {what} | {m:+.1f} | [{lo:.1f}, {hi:.1f}] | {p:.3g} | {h:.3g} | {n} |")
