"""pgae's Python API against an independent NumPy reference written here (plain loops over
the formulas of the paper and of CleanRL's ppo.py), with hypothesis on random episodes."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pgae

# ---------------------------------------------------------------------------------------------
# The reference: naive loops, nothing shared with pgae.


def ref_window_gae(r, v, nv, te, tr, gamma, lam, bootstrap="value"):
    """Truncated GAE (Eq. 13) of one window of one env: its last step is the cut."""
    n = len(r)
    adv = np.zeros(n, dtype=np.float64)
    nxt = 0.0
    for t in reversed(range(n)):
        if t == n - 1:
            if bootstrap == "value":
                boot = 0.0 if te[t] else 1.0
            else:  # "zero": no bootstrap at the cut, but a time limit still bootstraps
                boot = 1.0 if (tr[t] and not te[t]) else 0.0
            adv[t] = r[t] + gamma * boot * nv[t] - v[t]
        else:
            not_term = 0.0 if te[t] else 1.0
            not_done = 0.0 if (te[t] or tr[t]) else 1.0
            adv[t] = r[t] + gamma * not_term * nv[t] - v[t] + gamma * lam * not_done * nxt
        nxt = adv[t]
    return adv


def ref_full_gae(r, v, nv, te, tr, gamma, lam):
    """Full-episode GAE (Eq. 16): NaN for the trailing episode that does not end in the data."""
    n = len(r)
    out = np.full(n, np.nan)
    end = n
    while end > 0 and not (te[end - 1] or tr[end - 1]):
        end -= 1
    if end > 0:
        out[:end] = ref_window_gae(r[:end], v[:end], nv[:end], te[:end], tr[:end], gamma, lam)
    return out


def ref_table(r, v, nv, te, tr, gamma, lam, horizon, partial, bootstrap="value"):
    """Algorithm 1 over one env's sequence: windows of T, each uses max(ε, last end + 1)."""
    n = len(r)
    start = np.full(n, -1)
    used = np.zeros(n, bool)
    trunc = np.full(n, np.nan)
    full = ref_full_gae(r, v, nv, te, tr, gamma, lam)
    s = 0
    while s + horizon <= n:
        w = slice(s, s + horizon)
        a = ref_window_gae(r[w], v[w], nv[w], te[w], tr[w], gamma, lam, bootstrap)
        ends = [k for k in range(horizon) if te[s + k] or tr[s + k]]
        u = max(partial, (ends[-1] + 1) if ends else 0)
        start[s:s + u] = s
        used[s:s + u] = True
        trunc[s:s + u] = a[:u]
        s += u
    ret = trunc + v
    return start, used, trunc, full, full - trunc, ret


def cleanrl_gae(rewards, values, dones, next_value, next_done, gamma, lam):
    """CleanRL ppo.py's loop, verbatim in NumPy."""
    num_steps = rewards.shape[0]
    advantages = np.zeros_like(rewards, dtype=np.float64)
    lastgaelam = 0
    for t in reversed(range(num_steps)):
        if t == num_steps - 1:
            nextnonterminal = 1.0 - next_done
            nextvalues = next_value
        else:
            nextnonterminal = 1.0 - dones[t + 1]
            nextvalues = values[t + 1]
        delta = rewards[t] + gamma * nextvalues * nextnonterminal - values[t]
        advantages[t] = lastgaelam = delta + gamma * lam * nextnonterminal * lastgaelam
    return advantages, advantages + values


# ---------------------------------------------------------------------------------------------
# Random episodes.


@st.composite
def sequences(draw, max_len=60):
    n = draw(st.integers(1, max_len))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    r = rng.normal(size=n).astype(np.float32)
    v = rng.normal(size=n).astype(np.float32)
    nv = np.roll(v, -1).astype(np.float32)
    nv[-1] = rng.normal()
    p_end = draw(st.sampled_from([0.0, 0.05, 0.2]))
    ends = rng.random(n) < p_end
    tr = ends & (rng.random(n) < 0.3)
    te = ends & ~tr
    # V of the final observation at truncations differs from the next row's value
    nv[tr] = rng.normal(size=tr.sum())
    return r, v, nv, te, tr


def close(a, b, tol=2e-4):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b)), (a, b)
    m = ~np.isnan(a)
    np.testing.assert_allclose(a[m], b[m], rtol=tol, atol=tol)


@settings(max_examples=150, deadline=None)
@given(seq=sequences(), data=st.data())
def test_gae_table_matches_the_reference(seq, data):
    r, v, nv, te, tr = seq
    n = len(r)
    horizon = data.draw(st.integers(1, n))
    partial = data.draw(st.integers(1, horizon))
    gamma = data.draw(st.sampled_from([0.0, 0.9, 0.99, 1.0]))
    lam = data.draw(st.sampled_from([0.0, 0.5, 0.95, 1.0]))
    bootstrap = data.draw(st.sampled_from(["value", "zero"]))
    out = pgae.gae(r, v, nv, te, tr, gamma=gamma, lam=lam, horizon=horizon, partial=partial, bootstrap=bootstrap)
    start, used, trunc, full, bias, ret = ref_table(r, v, nv, te, tr, gamma, lam, horizon, partial, bootstrap)
    np.testing.assert_array_equal(out["window_start"], start)
    assert out["window_start"].dtype == np.int64
    np.testing.assert_array_equal(out["used"], used)
    close(out["truncated_advantage"], trunc)
    close(out["full_advantage"], full)
    close(out["bias"], bias)
    close(out["return"], ret)


@settings(max_examples=100, deadline=None)
@given(seq=sequences(), data=st.data())
def test_truncated_equals_full_where_the_window_holds_the_episode_end(seq, data):
    r, v, nv, te, tr = seq
    horizon = data.draw(st.integers(1, len(r)))
    out = pgae.gae(r, v, nv, te, tr, gamma=0.99, lam=0.95, horizon=horizon)
    done = te | tr
    for t in np.flatnonzero(out["used"]):
        s = out["window_start"][t]
        if done[t:s + horizon].any():
            assert abs(out["bias"][t]) <= 1e-4 * (1 + abs(out["full_advantage"][t])), t


@settings(max_examples=100, deadline=None)
@given(seq=sequences(), data=st.data())
def test_bias_follows_gamma_lambda_to_the_window_end(seq, data):
    """Eq. 19: where no episode ends between t and the window's last step, B_t = (γλ)^{T−1−t} B_{T−1}."""
    r, v, nv, te, tr = seq
    horizon = data.draw(st.integers(1, len(r)))
    gamma, lam = 0.99, 0.9
    out = pgae.gae(r, v, nv, te, tr, gamma=gamma, lam=lam, horizon=horizon)
    done = te | tr
    b = out["bias"].astype(np.float64)
    for t in np.flatnonzero(out["used"] & ~np.isnan(b)):
        s = out["window_start"][t]
        last = s + horizon - 1
        if not done[t:last + 1].any() and not np.isnan(b[last]):
            want = (gamma * lam) ** (last - t) * b[last]
            assert abs(b[t] - want) <= 1e-3 * (1 + abs(want)), (t, b[t], want)


def test_two_d_columns_are_independent_sequences():
    rng = np.random.default_rng(3)
    T, N = 40, 5
    r, v = rng.normal(size=(T, N)).astype(np.float32), rng.normal(size=(T, N)).astype(np.float32)
    nv = rng.normal(size=(T, N)).astype(np.float32)
    te = rng.random((T, N)) < 0.1
    tr = np.zeros((T, N), bool)
    out = pgae.gae(r, v, nv, te, tr, horizon=16, partial=8)
    for k, x in out.items():
        assert x.shape == (T, N), k
    for e in range(N):
        one = pgae.gae(r[:, e], v[:, e], nv[:, e], te[:, e], tr[:, e], horizon=16, partial=8)
        for k in out:
            close(out[k][:, e], one[k], tol=0) if k not in ("window_start", "used") else np.testing.assert_array_equal(out[k][:, e], one[k])


def test_defaults_one_window_plain_ppo():
    r = np.ones(5, np.float32)
    z = np.zeros(5, np.float32)
    f = np.zeros(5, bool)
    out = pgae.gae(r, z, z, f, f)
    assert out["used"].all() and (out["window_start"] == 0).all()
    assert np.isnan(out["full_advantage"]).all()  # the episode never ends in the data


# ---------------------------------------------------------------------------------------------
# truncated_gae: CleanRL's layout.


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_truncated_gae_is_cleanrls_loop(data):
    T = data.draw(st.integers(1, 50))
    N = data.draw(st.integers(1, 9))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31 - 1)))
    rewards = rng.normal(size=(T, N)).astype(np.float32)
    values = rng.normal(size=(T, N)).astype(np.float32)
    dones = (rng.random((T, N)) < 0.15).astype(np.float32)  # CleanRL keeps them as floats
    last_value = rng.normal(size=N).astype(np.float32)
    last_done = (rng.random(N) < 0.15).astype(np.float32)
    gamma, lam = 0.99, 0.95
    out = pgae.truncated_gae(rewards, values, dones, last_value, last_done, gamma=gamma, lam=lam)
    adv, ret = cleanrl_gae(rewards, values, dones, last_value, last_done, gamma, lam)
    close(out["advantages"], adv)
    close(out["returns"], ret)
    assert out["advantages"].dtype == np.float32
    assert out["used"].all() and out["used_rows"] == T


def test_truncated_gae_partial_split():
    T, N = 8, 3
    rewards = np.ones((T, N), np.float32)
    values = np.zeros((T, N), np.float32)
    dones = np.zeros((T, N), bool)
    dones[6, 1] = True  # env 1: the step before row 6 ended an episode (transition 5)
    out = pgae.truncated_gae(rewards, values, dones, np.zeros(N), np.zeros(N, bool), partial=4)
    np.testing.assert_array_equal(out["used_len"], [4, 6, 4])
    assert out["used_rows"] == 4
    np.testing.assert_array_equal(out["used"].sum(axis=0), [4, 6, 4])


def test_truncated_gae_with_gymnasium_flags_bootstraps_truncations():
    rng = np.random.default_rng(7)
    T, N = 30, 4
    r, v = rng.normal(size=(T, N)).astype(np.float32), rng.normal(size=(T, N)).astype(np.float32)
    te = rng.random((T, N)) < 0.05
    tr = (rng.random((T, N)) < 0.05) & ~te
    lv = rng.normal(size=N).astype(np.float32)
    nv = np.concatenate([v[1:], lv[None]], axis=0)
    nv[tr] = rng.normal(size=tr.sum())
    out = pgae.truncated_gae(r, v, None, lv, None, terminated=te, truncated=tr, next_values=nv)
    for e in range(N):
        close(out["advantages"][:, e], ref_window_gae(r[:, e], v[:, e], nv[:, e], te[:, e], tr[:, e], 0.99, 0.95))
    with pytest.raises(ValueError, match="next_values"):
        pgae.truncated_gae(r, v, None, lv, None, terminated=te, truncated=tr | (np.arange(N) == 0))


def test_one_env_sequences_work_in_truncated_gae():
    r = np.array([1.0, 1.0, 1.0], np.float32)
    out = pgae.truncated_gae(r, np.zeros(3), np.array([0, 0, 1]), 0.5, False, gamma=1.0, lam=1.0)
    adv, _ = cleanrl_gae(r[:, None], np.zeros((3, 1)), np.array([[0], [0], [1]]), np.array([0.5]), np.array([0.0]), 1.0, 1.0)
    close(out["advantages"], adv[:, 0])


# ---------------------------------------------------------------------------------------------
# Bad input: ValueError naming the argument (and the index).


def test_bad_input_names_the_argument():
    z = np.zeros(4, np.float32)
    f = np.zeros(4, bool)
    x = z.copy()
    x[2] = np.nan
    with pytest.raises(ValueError, match=r"`value`\[2\]"):
        pgae.gae(z, x, z, f, f)
    y = np.zeros((4, 3), np.float32)
    y[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"`rewards`\[1, 2\]"):
        pgae.truncated_gae(y, np.zeros((4, 3)), np.zeros((4, 3)), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"partial \(ε\)"):
        pgae.gae(z, z, z, f, f, horizon=2, partial=3)
    with pytest.raises(ValueError, match="gamma"):
        pgae.gae(z, z, z, f, f, gamma=1.5)
    with pytest.raises(ValueError, match="lam"):
        pgae.truncated_gae(z, z, f, 0.0, False, lam=-0.1)
    with pytest.raises(ValueError, match=r"`next_value` has shape \[3\]"):
        pgae.gae(z, z, z[:3], f, f)
    with pytest.raises(ValueError, match="must hold numbers"):
        pgae.gae(np.array(["a"] * 4), z, z, f, f)
    with pytest.raises(ValueError, match=r"`terminated`\[1\] = 2"):
        pgae.gae(z, z, z, np.array([0, 2, 0, 0]), f)
    d = np.zeros((4, 3), np.float32)
    d[1, 0] = 0.5  # CleanRL's float dones are read as they are: a value that is not 0/1
    with pytest.raises(ValueError, match=r"`dones`\[1, 0\] = 0.5"):
        pgae.truncated_gae(np.zeros((4, 3)), np.zeros((4, 3)), d, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"`last_done`\[2\] = 2"):
        pgae.truncated_gae(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)), np.zeros(3), np.array([0, 0, 2], np.float32))
    with pytest.raises(ValueError, match="1-D or 2-D"):
        pgae.gae(np.zeros((2, 2, 2)), z, z, f, f)
    with pytest.raises(ValueError, match="last_value"):
        pgae.truncated_gae(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="bootstrap"):
        pgae.gae(z, z, z, f, f, bootstrap="none")
    with pytest.raises(ValueError, match="horizon"):
        pgae.BiasProbe(horizon=None)
    with pytest.raises(ValueError, match="horizon"):
        pgae.gae(z, z, z, f, f, horizon=0)


# ---------------------------------------------------------------------------------------------
# BiasProbe against the reference: B_t by position and Var(Â_t) by position.


def synthetic_rollouts(rng, T, N, k, p_end=0.04):
    """k rollouts of a random MDP in CleanRL's layout, with Gymnasium's flags per step."""
    total = T * k
    r = rng.normal(size=(total, N)).astype(np.float32)
    v = rng.normal(size=(total + 1, N)).astype(np.float32)
    ends = rng.random((total, N)) < p_end
    tr = ends & (rng.random((total, N)) < 0.25)
    te = ends & ~tr
    nv = v[1:].copy()
    nv[tr] = rng.normal(size=tr.sum())
    return r, v[:-1], nv, te, tr


@pytest.mark.parametrize("partial", [None, 6])
def test_bias_probe_against_the_reference(partial):
    rng = np.random.default_rng(11)
    T, N, k = 16, 3, 12
    g, l = 0.97, 0.9
    r, v, nv, te, tr = synthetic_rollouts(rng, T, N, k)
    eps = T if partial is None else partial
    # Reference: each env's sequence through Algorithm 1 (windows of T that advance by their
    # used length), B_t by position in the window for the used steps whose episode ended.
    by_pos = [[] for _ in range(T)]
    adv_pos = [[] for _ in range(T)]
    probe = pgae.BiasProbe(gamma=g, lam=l, horizon=T, partial=partial)
    # Feed the same windows to the probe: per env a window starts where its last one's used
    # steps stopped; the probe gets T rows per env per rollout.
    starts = np.zeros(N, int)
    ref = []
    for e in range(N):
        st_, used, trunc, full, bias, _ = ref_table(r[:, e], v[:, e], nv[:, e], te[:, e], tr[:, e], g, l, T, eps)
        ref.append((st_, used, trunc, full, bias))
    rollouts = 0
    fed = []
    while all(starts[e] + T <= len(r) for e in range(N)):
        idx = np.stack([starts + t for t in range(T)])  # (T, N) rows of each env's window
        cols = np.arange(N)[None, :]
        adv = np.zeros((T, N), np.float32)
        used = np.zeros(N, int)
        for e in range(N):
            w = slice(starts[e], starts[e] + T)
            adv[:, e] = ref_window_gae(r[w, e], v[w, e], nv[w, e], te[w, e], tr[w, e], g, l)
            ends = np.flatnonzero(te[w, e] | tr[w, e])
            used[e] = max(eps, ends[-1] + 1 if ends.size else 0)
        probe.update(r[idx, cols], v[idx, cols], nv[idx, cols], te[idx, cols], tr[idx, cols], adv)
        for e in range(N):
            for p in range(used[e]):
                adv_pos[p].append(adv[p, e])
                fed.append((e, starts[e] + p, p))
        starts += used
        rollouts += 1
    # A used step has a B_t once its episode's end has been fed (as a used step); |B_t| and
    # its counts by position are over the steps whose episode went on past their window
    # (Eq. 19's; the others' B_t is 0 up to rounding).
    open_pos = [[] for _ in range(T)]
    for e, t, p in fed:
        ends_after = np.flatnonzero(te[t:, e] | tr[t:, e])
        if ends_after.size and t + ends_after[0] < starts[e]:
            by_pos[p].append(ref[e][4][t])
            if ends_after[0] > T - 1 - p:
                open_pos[p].append(abs(ref[e][4][t]))
    s = probe.summary()
    assert s["rollouts"] == rollouts
    assert s["samples"] == sum(len(x) for x in by_pos) > 50
    want = np.array([np.mean(x) if x else np.nan for x in by_pos])
    close(s["mean_bias_by_position"], want, tol=1e-3)
    close(s["mean_abs_bias_by_position"], np.array([np.mean(x) if x else np.nan for x in open_pos]), tol=1e-3)
    np.testing.assert_array_equal(s["count_by_position"], [len(x) for x in open_pos])
    var = np.array([np.var(x, ddof=1) if len(x) > 1 else np.nan for x in adv_pos])
    close(s["advantage_variance_by_position"], var, tol=1e-3)
    assert s["gamma_lambda"] == pytest.approx(g * l, rel=1e-6)
    assert s["horizon"] == T and s["partial"] == eps


def test_bias_probe_writes_an_rrd(tmp_path):
    rng = np.random.default_rng(2)
    T, N = 32, 2
    path = tmp_path / "probe.rrd"
    probe = pgae.BiasProbe(horizon=T, rerun=f"save={path}")
    r, v, nv, te, tr = synthetic_rollouts(rng, T, N, 6, p_end=0.1)
    for i in range(6):
        rows = slice(i * T, (i + 1) * T)
        out = pgae.truncated_gae(r[rows], v[rows], None, nv[rows][-1], None, terminated=te[rows], truncated=tr[rows], next_values=nv[rows])
        probe.update(r[rows], v[rows], nv[rows], te[rows], tr[rows], out["advantages"])
    assert probe.flush()
    del probe
    data = path.read_bytes()
    assert len(data) > 1000 and data[:4] == b"RRF2"
    # the trainer's entities: the profile of the recent rollouts, env 0's advantages
    assert b"bias/profile/recent" in data and b"advantage/truncated" in data


def test_bias_probe_refuses_bad_rollouts():
    probe = pgae.BiasProbe(horizon=4)
    z = np.zeros((4, 2), np.float32)
    f = np.zeros((4, 2), bool)
    with pytest.raises(ValueError, match="horizon is 4"):
        probe.update(np.zeros((5, 2)), z, z, f, f, z)
    x = z.copy()
    x[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"`advantages`\[3, 1\]"):
        probe.update(z, z, z, f, f, x)
    with pytest.raises(ValueError, match="used"):
        probe.update(z, z, z, f, f, z, used=[5, 4])
    with pytest.raises(ValueError, match="rerun"):
        pgae.BiasProbe(horizon=4, rerun="sideways")


# ---------------------------------------------------------------------------------------------
# #47: the API's arrays fuzzed. Arbitrary shapes, dtypes, lengths and values (NaN, inf, huge,
# negative flags, empty, 0-d, 3-d, strings, None, nested lists): every call returns a result or
# raises ValueError / TypeError with a message, never a panic (pyo3's PanicException) or a crash.

_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.integers(-(2**40), 2**40),
    st.booleans(),
)


@st.composite
def arbitrary_array(draw):
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return None
    if kind == 1:
        return draw(_scalars)
    if kind == 2:
        return draw(st.lists(_scalars, max_size=6))
    if kind == 3:
        return np.array(draw(st.lists(st.text(max_size=3), max_size=5)))
    shape = tuple(draw(st.lists(st.integers(0, 6), min_size=0, max_size=3)))
    dtype = draw(st.sampled_from([np.float32, np.float64, np.int64, np.int8, np.uint8, bool, np.float16, object]))
    size = int(np.prod(shape)) if shape else 1
    vals = draw(st.lists(_scalars, min_size=size, max_size=size))
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.array(vals, dtype=object).reshape(shape).astype(dtype)
    except (OverflowError, ValueError, TypeError):
        return np.zeros(shape, dtype=np.float32)


def _call_is_answered(f, *args, **kwargs):
    try:
        f(*args, **kwargs)
    except (ValueError, TypeError) as e:
        assert str(e).strip(), f"an empty error from {f.__name__}"
    except BaseException as e:  # a PanicException derives from BaseException
        raise AssertionError(f"{f.__name__} raised {type(e).__name__}: {e}") from e


@settings(max_examples=400, deadline=None)
@given(
    cols=st.lists(arbitrary_array(), min_size=5, max_size=5),
    horizon=st.one_of(st.none(), st.integers(-3, 2**40)),
    partial=st.one_of(st.none(), st.integers(-3, 70)),
    gamma=st.floats(allow_nan=True, allow_infinity=True),
)
def test_fuzz_gae_arguments(cols, horizon, partial, gamma):
    kw = {"gamma": gamma}
    if horizon is not None:
        kw["horizon"] = horizon
    if partial is not None:
        kw["partial"] = partial
    _call_is_answered(pgae.gae, *cols, **kw)


@settings(max_examples=400, deadline=None)
@given(
    cols=st.lists(arbitrary_array(), min_size=5, max_size=5),
    partial=st.one_of(st.none(), st.integers(-3, 70)),
    lam=st.floats(allow_nan=True, allow_infinity=True),
)
def test_fuzz_truncated_gae_arguments(cols, partial, lam):
    kw = {"lam": lam}
    if partial is not None:
        kw["partial"] = partial
    _call_is_answered(pgae.truncated_gae, *cols, **kw)
