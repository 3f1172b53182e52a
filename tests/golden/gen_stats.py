"""Golden values for pgae's statistics (src/experiments/stats.rs), from scipy and rliable 1.2.0.

    python3 -m venv v && v/bin/pip install rliable==1.2.0 && v/bin/python tests/golden/gen_stats.py

writes tests/golden/stats.json. Exact statistics (tests, quantiles, Wilson, trimmed means,
probability of improvement, performance profiles) are compared to 1e-6; bootstrap intervals,
whose random draws differ between numpy and pgae, to a tolerance stated in the file.
"""
import json
import os

import numpy as np
import scipy
import scipy.stats as st
from rliable import library as rly
from rliable import metrics

rng = np.random.default_rng(20261217)

# Paired samples like a seed-matched sweep: 10 seeds, two arms, one with ties and zeros.
pairs = []
for k, (n, shift, sd) in enumerate([(10, 120.0, 300.0), (10, -40.0, 80.0), (5, 10.0, 5.0), (8, 0.0, 1.0), (60, 0.3, 1.0)]):
    y = rng.normal(1000.0, 400.0, n).round(1)
    x = (y + rng.normal(shift, sd, n)).round(1)
    if k == 3:
        x[0] = y[0]          # a zero difference (dropped by Wilcoxon)
        x[2] = y[2] + 1.0
        x[3] = y[3] + 1.0    # tied |d| (normal approximation)
    pairs.append((x.tolist(), y.tolist()))

tests = []
for x, y in pairs:
    tr = st.ttest_rel(x, y)
    tw = st.ttest_ind(x, y, equal_var=False)
    wx = st.wilcoxon(x, y)  # method="auto", two-sided, zero_method="wilcox"
    tests.append({
        "x": x, "y": y,
        "paired_t": [float(tr.statistic), float(tr.pvalue)],
        "welch_t": [float(tw.statistic), float(tw.pvalue)],
        "wilcoxon": [float(wx.statistic), float(wx.pvalue)],
    })

# Holm's adjustment, written out (statsmodels' multipletests(method="holm") in a few lines).
def holm(p):
    p = np.asarray(p, float)
    order = np.argsort(p)
    m = len(p)
    adj = np.empty(m)
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        adj[i] = running
    return adj.tolist()

family = [t["paired_t"][1] for t in tests]

quantiles = [[p, df, float(st.t.ppf(p, df))] for p in (0.975, 0.95, 0.5, 0.025) for df in (1, 2, 3, 4, 9, 29, 7.5)]
wilson = []
for k, n in [(0, 10), (3, 10), (10, 10), (47, 100), (1, 282)]:
    ci = st.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    wilson.append([k, n, float(ci.low), float(ci.high)])

# Normalized scores of 4 tasks × 10 runs for the aggregate metrics (rliable's layout:
# scores[runs, tasks]).
scores_a = rng.normal(0.6, 0.25, (10, 4))
scores_b = rng.normal(0.5, 0.25, (10, 4))
reps = 20000
aggs = {
    "IQM": metrics.aggregate_iqm,
    "mean": metrics.aggregate_mean,
    "median": metrics.aggregate_median,
    "optimality gap": metrics.aggregate_optimality_gap,
}
point, ci = rly.get_interval_estimates({"a": scores_a}, lambda s: np.array([f(s) for f in aggs.values()]), reps=reps)
aggregate = {name: {"value": float(point["a"][i]), "ci": [float(ci["a"][0][i]), float(ci["a"][1][i])]} for i, name in enumerate(aggs)}
poi_point, poi_ci = rly.get_interval_estimates({"a,b": (scores_a, scores_b)}, metrics.probability_of_improvement, reps=reps)
taus = np.linspace(0.0, 1.2, 13)
profile, profile_ci = rly.create_performance_profile({"a": scores_a}, taus, reps=reps)

out = {
    "generator": f"tests/golden/gen_stats.py (scipy {scipy.__version__}, numpy {np.__version__}, rliable 1.2.0)",
    "tests": tests,
    "holm": {"p": family, "adjusted": holm(family)},
    "t_quantiles": quantiles,
    "wilson": wilson,
    "trim_mean": [[list(map(float, v)), float(st.trim_mean(v, 0.25))] for v in (scores_a[:, 0], scores_a.ravel(), [3.0, 1.0, 2.0])],
    "scores_a": scores_a.T.tolist(),
    "scores_b": scores_b.T.tolist(),
    "aggregate": aggregate,
    "probability_of_improvement": {"value": float(poi_point["a,b"]), "ci": np.asarray(poi_ci["a,b"], float).ravel().tolist()},
    "profile": {"taus": taus.tolist(), "fraction": profile["a"].tolist(),
                "ci": np.asarray(profile_ci["a"], float).tolist()},
    "bootstrap_reps": reps,
    "bootstrap_tolerance": "each interval end within 0.02 (normalized scores ~0–1) of rliable's: the random draws differ",
}
path = os.path.join(os.path.dirname(__file__), "stats.json")
with open(path, "w") as f:
    json.dump(out, f, indent=1)
print("wrote", path)
