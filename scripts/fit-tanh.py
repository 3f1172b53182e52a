"""Fits the rational tanh of src/ppo/fused/dense.rs (`tanh_f32`): tanh(x) ≈ x·P(x²)/Q(x²) on
[0, 9], P and Q of degree 4 with P(0) = Q(0) = 1 (so tiny x give x exactly), minimizing the
largest relative error (weighted least squares, Loeb's linearization with Lawson reweighting),
then checks the coefficients as the Rust code evaluates them (f32, Horner, no FMA) against
tanh in f64. Prints the coefficients as f32 and the worst relative error.
Run: python3 scripts/fit-tanh.py (needs numpy; e.g. the venv of scripts/test-python.sh)."""
import numpy as np

C = 9.0  # beyond it tanh is 1.0 in f32


def fit(deg=4, iters=60):
    x = np.concatenate([np.linspace(1e-4, C, 40000), np.geomspace(1e-6, 1e-1, 2000)])
    t, s = np.tanh(x), x * x
    w, q_prev = np.ones_like(x), np.ones_like(x)
    for _ in range(iters):
        a = np.column_stack([x * s**k for k in range(1, deg + 1)] + [-t * s**k for k in range(1, deg + 1)])
        wt = w / (t * q_prev)
        c, *_ = np.linalg.lstsq(a * wt[:, None], (t - x) * wt, rcond=None)
        p, q = np.r_[1.0, c[:deg]], np.r_[1.0, c[deg:]]
        q_prev = np.polyval(q[::-1], s)
        err = np.abs((x * np.polyval(p[::-1], s) / q_prev - t) / t)
        w = w * (1 + 50 * err / err.max())
        w /= w.mean()
    return p.astype(np.float32), q.astype(np.float32)


def f32_tanh(p, q, x):
    f = np.float32
    a = np.minimum(np.abs(x), f(C)).astype(f)
    s = a * a
    hp, hq = np.full_like(s, p[-1]), np.full_like(s, q[-1])
    for k in range(len(p) - 2, -1, -1):
        hp, hq = (hp * s + p[k]).astype(f), (hq * s + q[k]).astype(f)
    return np.where(np.abs(x) > C, f(1), np.minimum((a * hp) / hq, f(1)))


p, q = fit()
xs = np.concatenate([np.arange(1, 2_000_001) * 1e-5, np.geomspace(1e-38, 3, 100_000)]).astype(np.float32)
rel = np.abs(f32_tanh(p, q, xs) - np.tanh(xs.astype(np.float64))) / np.tanh(xs.astype(np.float64))
print("P:", ", ".join("%.9e" % v for v in p))
print("Q:", ", ".join("%.9e" % v for v in q))
print("worst relative error in f32: %.3g at x = %g" % (rel.max(), xs[rel.argmax()]))
