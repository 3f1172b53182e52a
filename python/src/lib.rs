//! `pgae._pgae`: pgae's estimators and bias probe for Python, on NumPy arrays.
//!
//! The thin layer between NumPy and `pgae`'s own code: `pgae::gae` (the estimators of `pgae
//! gae` and of the trainer), `pgae::trainer::BiasProbe` (the trainer's bias tracker) and the
//! Rerun sink of `pgae train --rerun`. Nothing is computed here that pgae does not compute the
//! same way; the Python half (`python/pgae/__init__.py`) checks dtypes and turns lists and
//! tensors into the contiguous float32/bool arrays this layer reads without copying.
//!
//! Arrays are `(T,)` (one env in time order) or `(T, N)` time-major (N envs): the flat C-order
//! buffer of a `(T, N)` array is exactly pgae's `[t * N + env]` layout.

use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use pgae::gae::{self, Bootstrap, GaeError, GaeParams, Steps};
use pgae::trainer::{BiasProbe, ProbeRollout};

type F32s<'py> = PyReadonlyArrayDyn<'py, f32>;
type Flags<'py> = PyReadonlyArrayDyn<'py, bool>;

/// Episode-end flags as booleans, or as CleanRL keeps them (float32 0/1): read in one pass
/// without a conversion in Python.
#[derive(FromPyObject)]
enum FlagArray<'py> {
    Bool(PyReadonlyArrayDyn<'py, bool>),
    F32(PyReadonlyArrayDyn<'py, f32>),
}

impl FlagArray<'_> {
    fn shape(&self) -> Vec<usize> {
        match self {
            FlagArray::Bool(a) => a.shape().to_vec(),
            FlagArray::F32(a) => a.shape().to_vec(),
        }
    }

    /// Checks that every flag is 0 or 1, naming the first that is not.
    fn check(&self, name: &str, cols: usize, two_d: bool) -> PyResult<()> {
        if let FlagArray::F32(a) = self {
            let x = slice(name, a)?;
            if x.iter()
                .fold(false, |bad, &v| bad | ((v != 0.0) & (v != 1.0)))
            {
                let i = x.iter().position(|&v| v != 0.0 && v != 1.0).unwrap_or(0);
                return Err(value_error(format!(
                    "`{name}`{} = {}: flags must be booleans or 0/1",
                    index_text(i, cols, two_d),
                    x[i]
                )));
            }
        }
        Ok(())
    }

    /// Copies the flags into `out`, naming the first that is neither 0 nor 1.
    fn copy_into(&self, name: &str, out: &mut [bool], cols: usize, two_d: bool) -> PyResult<()> {
        match self {
            FlagArray::Bool(a) => out.copy_from_slice(slice(name, a)?),
            FlagArray::F32(a) => {
                self.check(name, cols, two_d)?;
                for (o, &v) in out.iter_mut().zip(slice(name, a)?) {
                    *o = v != 0.0;
                }
            }
        }
        Ok(())
    }
}

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// `(T,)` → (T, 1); `(T, N)` → (T, N).
fn rows_cols(name: &str, shape: &[usize]) -> PyResult<(usize, usize)> {
    match shape {
        [t] => Ok((*t, 1)),
        [t, n] => Ok((*t, *n)),
        _ => Err(value_error(format!(
            "`{name}` must be 1-D (T,) or 2-D (T, N) time-major, got shape {shape:?}"
        ))),
    }
}

fn same_shape(name: &str, got: &[usize], like: &str, want: &[usize]) -> PyResult<()> {
    if got != want {
        return Err(value_error(format!(
            "`{name}` has shape {got:?}, expected {want:?} (the shape of `{like}`)"
        )));
    }
    Ok(())
}

fn slice<'a, T: numpy::Element>(name: &str, a: &'a PyReadonlyArrayDyn<'_, T>) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| value_error(format!("`{name}` must be C-contiguous")))
}

/// A flat index of a `(T, N)` array as Python writes it.
fn index_text(flat: usize, cols: usize, two_d: bool) -> String {
    if two_d {
        format!("[{}, {}]", flat / cols, flat % cols)
    } else {
        format!("[{flat}]")
    }
}

/// pgae's error in the words of the Python API (argument names as in the signature).
fn gae_error(e: GaeError, cols: usize, two_d: bool, arg: &dyn Fn(&str) -> String) -> PyErr {
    match e {
        GaeError::NonFinite { name, index, value } => value_error(format!(
            "`{}`{} is {value}: rewards and values must be finite (check for NaN or infinity)",
            arg(name),
            index_text(index, cols, two_d)
        )),
        GaeError::Partial { partial, horizon } => value_error(format!(
            "partial (ε) must satisfy 1 <= partial <= horizon (T), got partial = {partial} with \
             T = {horizon}: lower `partial` or raise `horizon` (partial=None is ε = T, plain PPO)"
        )),
        GaeError::Gamma(g) => value_error(format!("`gamma` must be in [0, 1], got {g}")),
        GaeError::Lambda(l) => value_error(format!("`lam` (λ) must be in [0, 1], got {l}")),
        GaeError::Horizon(h) => value_error(format!("`horizon` must be at least 1, got {h}")),
        GaeError::Bootstrap(b) => value_error(format!(
            "`bootstrap` must be \"value\" or \"zero\", got {b:?}"
        )),
        other => value_error(other.to_string()),
    }
}

fn params(gamma: f32, lam: f32, bootstrap: &str) -> PyResult<GaeParams> {
    let b: Bootstrap = bootstrap
        .parse()
        .map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))?;
    GaeParams::new(gamma, lam, b).map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))
}

fn nan_if_none(x: Option<f32>) -> f32 {
    x.unwrap_or(f32::NAN)
}

/// The `pgae gae` table for each column: see `pgae.gae`.
#[pyfunction]
#[pyo3(signature = (reward, value, next_value, terminated, truncated, gamma, lam, horizon, partial, bootstrap))]
#[allow(clippy::too_many_arguments)]
fn gae_table<'py>(
    py: Python<'py>,
    reward: F32s<'py>,
    value: F32s<'py>,
    next_value: F32s<'py>,
    terminated: Flags<'py>,
    truncated: Flags<'py>,
    gamma: f32,
    lam: f32,
    horizon: Option<usize>,
    partial: Option<usize>,
    bootstrap: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let shape = reward.shape().to_vec();
    let (t, n) = rows_cols("reward", &shape)?;
    same_shape("value", value.shape(), "reward", &shape)?;
    same_shape("next_value", next_value.shape(), "reward", &shape)?;
    same_shape("terminated", terminated.shape(), "reward", &shape)?;
    same_shape("truncated", truncated.shape(), "reward", &shape)?;
    let two_d = shape.len() == 2;
    let p = params(gamma, lam, bootstrap)?;
    let horizon = horizon.unwrap_or(t);
    let partial = partial.unwrap_or(horizon);
    let name = |s: &str| s.to_string();
    gae::validate_partial(horizon, partial).map_err(|e| gae_error(e, n, two_d, &name))?;
    let (r, v, nv) = (
        slice("reward", &reward)?,
        slice("value", &value)?,
        slice("next_value", &next_value)?,
    );
    let (te, tr) = (
        slice("terminated", &terminated)?,
        slice("truncated", &truncated)?,
    );
    let len = t * n;
    let out = py.detach(|| -> Result<_, GaeError> {
        let mut start = vec![-1i64; len];
        let mut used = vec![false; len];
        let mut trunc = vec![f32::NAN; len];
        let mut full = vec![f32::NAN; len];
        let mut bias = vec![f32::NAN; len];
        let mut ret = vec![f32::NAN; len];
        let mut col = gae::Columns::zeros(t);
        for env in 0..n {
            for k in 0..t {
                let i = k * n + env;
                col.reward[k] = r[i];
                col.value[k] = v[i];
                col.next_value[k] = nv[i];
                col.terminated[k] = te[i];
                col.truncated[k] = tr[i];
            }
            let reports =
                gae::analyze(&p, &col.steps(), horizon, partial).map_err(|e| match e {
                    // The column's step index → the flat index of the array.
                    GaeError::NonFinite { name, index, value } => GaeError::NonFinite {
                        name,
                        index: index * n + env,
                        value,
                    },
                    e => e,
                })?;
            for rep in reports {
                let i = rep.t * n + env;
                start[i] = rep.window_start.map_or(-1, |s| s as i64);
                used[i] = rep.used;
                trunc[i] = nan_if_none(rep.truncated_advantage);
                full[i] = nan_if_none(rep.full_advantage);
                bias[i] = nan_if_none(rep.bias);
                ret[i] = nan_if_none(rep.ret);
            }
        }
        Ok((start, used, trunc, full, bias, ret))
    });
    let (start, used, trunc, full, bias, ret) = out.map_err(|e| gae_error(e, n, two_d, &name))?;
    let d = PyDict::new(py);
    d.set_item(
        "window_start",
        start.into_pyarray(py).reshape(shape.clone())?,
    )?;
    d.set_item("used", used.into_pyarray(py).reshape(shape.clone())?)?;
    for (k, x) in [
        ("truncated_advantage", trunc),
        ("full_advantage", full),
        ("bias", bias),
        ("return", ret),
    ] {
        d.set_item(k, x.into_pyarray(py).reshape(shape.clone())?)?;
    }
    Ok(d)
}

/// GAE in CleanRL's and SB3's rollout layout: see `pgae.truncated_gae`.
#[pyfunction]
#[pyo3(signature = (rewards, values, dones, last_value, last_done, gamma, lam, partial, terminated, truncated, next_values, bootstrap))]
#[allow(clippy::too_many_arguments)]
fn rollout_gae<'py>(
    py: Python<'py>,
    rewards: F32s<'py>,
    values: F32s<'py>,
    dones: Option<FlagArray<'py>>,
    last_value: F32s<'py>,
    last_done: Option<FlagArray<'py>>,
    gamma: f32,
    lam: f32,
    partial: Option<usize>,
    terminated: Option<FlagArray<'py>>,
    truncated: Option<FlagArray<'py>>,
    next_values: Option<F32s<'py>>,
    bootstrap: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let shape = rewards.shape().to_vec();
    let (t, n) = rows_cols("rewards", &shape)?;
    let two_d = shape.len() == 2;
    same_shape("values", values.shape(), "rewards", &shape)?;
    let lv_shape: Vec<usize> = if two_d { vec![n] } else { vec![] };
    let lv_ok = last_value.shape() == lv_shape.as_slice() || last_value.shape() == [n];
    if !lv_ok {
        return Err(value_error(format!(
            "`last_value` has shape {:?}, expected {lv_shape:?}: V of the observation after the \
             rollout's last step, one per env",
            last_value.shape()
        )));
    }
    let p = params(gamma, lam, bootstrap)?;
    if t == 0 {
        return Err(value_error(
            "`rewards` is empty: a rollout needs at least one step",
        ));
    }
    let partial = partial.unwrap_or(t);
    let name = |s: &str| -> String {
        match s {
            "reward" => "rewards",
            "value" => "values",
            "next_value" => "next_values",
            other => other,
        }
        .to_string()
    };
    gae::validate_partial(t, partial).map_err(|e| gae_error(e, n, two_d, &name))?;
    let (r, v, lv) = (
        slice("rewards", &rewards)?,
        slice("values", &values)?,
        slice("last_value", &last_value)?,
    );
    if let Some(i) = lv.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "`last_value`[{i}] is {}: values must be finite (check for NaN or infinity)",
            lv[i]
        )));
    }
    let len = t * n;
    // CleanRL's layout as it comes (dones and last_done of one kind, no Gymnasium flags): one
    // pass over the arrays as they are (gae::rollout_gae_into). A non-finite input takes the
    // general path below, which names it.
    if terminated.is_none()
        && truncated.is_none()
        && next_values.is_none()
        && let (Some(d), Some(ld)) = (&dones, &last_done)
    {
        {
            same_shape("dones", &d.shape(), "rewards", &shape)?;
            if ld.shape().iter().product::<usize>() != n {
                return Err(value_error(format!(
                    "`last_done` has shape {:?}, expected {lv_shape:?} (one flag per env)",
                    ld.shape()
                )));
            }
            d.check("dones", n, two_d)?;
            ld.check("last_done", n, false)?;
            let (mut adv, mut ret) = (vec![0.0f32; len], vec![0.0f32; len]);
            // The episode end of transition k of env e (dones shifted by a row).
            let mut ends: Option<Vec<bool>> = None;
            let finite = match (d, ld) {
                (FlagArray::F32(a), FlagArray::F32(b)) => {
                    let (a, b) = (slice("dones", a)?, slice("last_done", b)?);
                    if partial < t {
                        ends = Some(a[n..].iter().chain(b).map(|x| *x != 0.0).collect());
                    }
                    let (av, rv) = (&mut adv, &mut ret);
                    Some(py.detach(|| {
                        gae::rollout_gae_into(gamma, lam, p.bootstrap, n, r, v, a, lv, b, av, rv)
                    }))
                }
                (FlagArray::Bool(a), FlagArray::Bool(b)) => {
                    let (a, b) = (slice("dones", a)?, slice("last_done", b)?);
                    if partial < t {
                        ends = Some(a[n..].iter().chain(b).copied().collect());
                    }
                    let (av, rv) = (&mut adv, &mut ret);
                    Some(py.detach(|| {
                        gae::rollout_gae_into(gamma, lam, p.bootstrap, n, r, v, a, lv, b, av, rv)
                    }))
                }
                _ => None,
            };
            if finite == Some(true) {
                return rollout_dict(py, &shape, t, n, partial, adv, ret, ends.as_deref());
            }
        }
    }
    // Episode ends of each transition: Gymnasium's flags as given, or CleanRL's `dones`
    // (dones[t] = obs t starts an episode, so transition t ended one iff dones[t + 1], and the
    // last iff last_done), counted as terminations as CleanRL and SB3 count them.
    let mut te = vec![false; len];
    let mut tr = vec![false; len];
    match (&terminated, &truncated) {
        (Some(a), Some(b)) => {
            same_shape("terminated", &a.shape(), "rewards", &shape)?;
            same_shape("truncated", &b.shape(), "rewards", &shape)?;
            a.copy_into("terminated", &mut te, n, two_d)?;
            b.copy_into("truncated", &mut tr, n, two_d)?;
        }
        (Some(_), None) | (None, Some(_)) => {
            return Err(value_error(
                "give `terminated` and `truncated` together (Gymnasium's two flags of each step), \
                 or neither (then `dones` and `last_done` mark the episode ends)",
            ));
        }
        (None, None) => {
            let (Some(d), Some(ld)) = (&dones, &last_done) else {
                return Err(value_error(
                    "`dones` and `last_done` are needed when `terminated`/`truncated` are not given",
                ));
            };
            same_shape("dones", &d.shape(), "rewards", &shape)?;
            if ld.shape().iter().product::<usize>() != n {
                return Err(value_error(format!(
                    "`last_done` has shape {:?}, expected {lv_shape:?} (one flag per env)",
                    ld.shape()
                )));
            }
            // dones[t + 1] ends transition t: row t of te is row t + 1 of dones.
            let mut d_all = vec![false; len];
            d.copy_into("dones", &mut d_all, n, two_d)?;
            te[..len - n].copy_from_slice(&d_all[n..]);
            ld.copy_into("last_done", &mut te[len - n..], n, false)?;
        }
    }
    // V(s_{t+1}): the next row's value, last_value after the last row; where the caller gives
    // next_values (V of the final observation at truncations), those.
    let mut nv = vec![0.0f32; len];
    nv[..len - n].copy_from_slice(&v[n..]);
    nv[len - n..].copy_from_slice(lv);
    if let Some(x) = &next_values {
        same_shape("next_values", x.shape(), "rewards", &shape)?;
        nv.copy_from_slice(slice("next_values", x)?);
    } else if tr.iter().any(|&x| x) {
        let i = tr.iter().position(|&x| x).unwrap_or(0);
        return Err(value_error(format!(
            "`truncated`{} is set but `next_values` is not given: a time-limit truncation \
             bootstraps from V of the final observation; pass next_values (T, N), or count the \
             step as terminated",
            index_text(i, n, two_d)
        )));
    }
    let adv = py
        .detach(|| -> Result<Vec<f32>, GaeError> {
            let steps = Steps {
                reward: r,
                value: v,
                next_value: &nv,
                terminated: &te,
                truncated: &tr,
            };
            let mut adv = vec![0.0f32; len];
            gae::truncated_gae_batch_into(&p, n, &steps, &mut adv)?;
            Ok(adv)
        })
        .map_err(|e| gae_error(e, n, two_d, &name))?;
    let ret: Vec<f32> = adv.iter().zip(v).map(|(a, v)| a + v).collect();
    let ends: Vec<bool> = te.iter().zip(&tr).map(|(a, b)| *a || *b).collect();
    rollout_dict(py, &shape, t, n, partial, adv, ret, Some(&ends))
}

/// `truncated_gae`'s result: advantages, returns and Algorithm 1's split. `ends`: each
/// transition's episode end, time-major (`None` with ε = T: every step is used).
#[allow(clippy::too_many_arguments)]
fn rollout_dict<'py>(
    py: Python<'py>,
    shape: &[usize],
    t: usize,
    n: usize,
    partial: usize,
    adv: Vec<f32>,
    ret: Vec<f32>,
    ends: Option<&[bool]>,
) -> PyResult<Bound<'py, PyDict>> {
    let len = t * n;
    let d = PyDict::new(py);
    d.set_item("advantages", adv.into_pyarray(py).reshape(shape.to_vec())?)?;
    d.set_item("returns", ret.into_pyarray(py).reshape(shape.to_vec())?)?;
    // Algorithm 1: each env trains on max(ε, last episode end + 1) steps; a vectorized env
    // that steps all its envs together trains on the first `used_rows` rows of every env and
    // carries the other T − used_rows rows into the next rollout.
    let used_len: Vec<usize> = match ends {
        Some(ends) if partial < t => (0..n)
            .map(|e| gae::used_len((0..t).map(|k| ends[k * n + e]), partial))
            .collect(),
        _ => vec![t; n],
    };
    let used_rows = used_len.iter().copied().min().unwrap_or(t);
    // Row by row (time-major, contiguous): row k of env e is used iff k < used_len[e].
    let mut used = vec![true; len];
    if used_rows < t {
        for (k, row) in used.chunks_exact_mut(n).enumerate().skip(used_rows) {
            for (u, &l) in row.iter_mut().zip(&used_len) {
                *u = k < l;
            }
        }
    }
    d.set_item("used", used.into_pyarray(py).reshape(shape.to_vec())?)?;
    let ul: Vec<i64> = used_len.iter().map(|&u| u as i64).collect();
    d.set_item("used_len", ul.into_pyarray(py))?;
    d.set_item("used_rows", used_rows)?;
    Ok(d)
}

/// The bias probe: see `pgae.BiasProbe`.
#[pyclass(name = "_BiasProbe", unsendable)]
struct PyBiasProbe {
    probe: BiasProbe,
    #[cfg(feature = "rerun")]
    sink: Option<pgae::telemetry::rerun_sink::RerunLogger>,
}

fn opt_array<'py>(py: Python<'py>, xs: &[Option<f64>]) -> Bound<'py, numpy::PyArray1<f64>> {
    xs.iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

fn summary_dict<'py>(py: Python<'py>, s: &gae::BiasSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", s.count)?;
    d.set_item("mean_abs_bias", s.mean_abs_bias)?;
    d.set_item("mean_bias", s.mean_bias)?;
    d.set_item("fitted_decay", s.fitted_decay)?;
    d.set_item("gamma_lambda", s.gamma_lambda)?;
    d.set_item("mean_bias_by_position", opt_array(py, &s.mean_by_position))?;
    d.set_item(
        "mean_abs_bias_by_position",
        opt_array(py, &s.mean_abs_by_position),
    )?;
    d.set_item(
        "sem_abs_bias_by_position",
        opt_array(py, &s.sem_abs_by_position),
    )?;
    d.set_item(
        "count_by_position",
        s.count_by_position.clone().into_pyarray(py),
    )?;
    d.set_item("eq19_by_position", opt_array(py, &s.theory_by_position))?;
    d.set_item("eq19_anchor", s.theory_anchor)?;
    Ok(d)
}

#[pymethods]
impl PyBiasProbe {
    #[new]
    #[pyo3(signature = (gamma, lam, horizon, partial, rerun, name))]
    fn new(
        gamma: f32,
        lam: f32,
        horizon: usize,
        partial: Option<usize>,
        rerun: Option<&str>,
        name: &str,
    ) -> PyResult<Self> {
        let probe = BiasProbe::new(gamma, lam, horizon, partial.unwrap_or(horizon))
            .map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))?;
        #[cfg(feature = "rerun")]
        let sink = match rerun {
            None => None,
            Some(spec) => {
                use pgae::telemetry::rerun_sink::{LogOptions, RerunLogger, RerunTarget};
                let target: RerunTarget = spec.parse().map_err(|e: String| {
                    value_error(format!(
                        "rerun={spec:?}: {e} (in Python: rerun=\"spawn\", \"save=run.rrd\" or \
                         \"connect=HOST:PORT\")"
                    ))
                })?;
                Some(
                    RerunLogger::new(&target, name, LogOptions::for_run(1, horizon))
                        .map_err(value_error)?,
                )
            }
        };
        #[cfg(not(feature = "rerun"))]
        if rerun.is_some() {
            let _ = name;
            return Err(value_error("this build of pgae has no Rerun sink"));
        }
        Ok(Self {
            probe,
            #[cfg(feature = "rerun")]
            sink,
        })
    }

    #[pyo3(signature = (reward, value, next_value, terminated, truncated, advantage, used))]
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        reward: F32s<'_>,
        value: F32s<'_>,
        next_value: F32s<'_>,
        terminated: Flags<'_>,
        truncated: Flags<'_>,
        advantage: F32s<'_>,
        used: Option<numpy::PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<()> {
        let shape = reward.shape().to_vec();
        let (t, n) = rows_cols("rewards", &shape)?;
        let two_d = shape.len() == 2;
        if t != self.probe.horizon {
            return Err(value_error(format!(
                "`rewards` has {t} rows, but the probe's horizon is {}: feed one rollout of T \
                 steps per call",
                self.probe.horizon
            )));
        }
        for (name, s) in [
            ("values", value.shape()),
            ("next_values", next_value.shape()),
            ("terminated", terminated.shape()),
            ("truncated", truncated.shape()),
            ("advantages", advantage.shape()),
        ] {
            same_shape(name, s, "rewards", &shape)?;
        }
        let used: Option<Vec<usize>> = match &used {
            None => None,
            Some(u) => Some(
                u.as_slice()
                    .map_err(|_| value_error("`used` must be C-contiguous"))?
                    .iter()
                    .enumerate()
                    .map(|(e, &x)| {
                        usize::try_from(x).map_err(|_| {
                            value_error(format!("`used`[{e}] = {x}: a count of steps, >= 0"))
                        })
                    })
                    .collect::<PyResult<_>>()?,
            ),
        };
        let r = ProbeRollout {
            num_envs: n,
            reward: slice("rewards", &reward)?,
            value: slice("values", &value)?,
            next_value: slice("next_values", &next_value)?,
            terminated: slice("terminated", &terminated)?,
            truncated: slice("truncated", &truncated)?,
            advantage: slice("advantages", &advantage)?,
            used: used.as_deref(),
        };
        let name = |s: &str| -> String {
            match s {
                "reward" => "rewards",
                "value" => "values",
                "next_value" => "next_values",
                "advantage" => "advantages",
                other => other,
            }
            .to_string()
        };
        let (ev, report) = self.probe.observe(&r).map_err(|e| match e {
            GaeError::Partial { partial, horizon } => value_error(format!(
                "`used` holds {partial}, more than the horizon T = {horizon}"
            )),
            e => gae_error(e, n, two_d, &name),
        })?;
        #[cfg(feature = "rerun")]
        if let Some(sink) = &mut self.sink {
            sink.log(&pgae::events::Event::Rollout(Box::new(ev)));
            sink.log_bias(self.probe.horizon, self.probe.partial, &report);
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (ev, report);
        Ok(())
    }

    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.probe.summary();
        let d = summary_dict(py, &s.overall)?;
        d.set_item("rollouts", s.rollouts)?;
        d.set_item("steps", s.steps)?;
        d.set_item("dropped_episodes", s.dropped_episodes)?;
        d.set_item("horizon", self.probe.horizon)?;
        d.set_item("partial", self.probe.partial)?;
        d.set_item(
            "advantage_variance_by_position",
            opt_array(py, &s.advantage_variance_by_position),
        )?;
        d.set_item(
            "advantage_mean_by_position",
            opt_array(py, &s.advantage_mean_by_position),
        )?;
        d.set_item(
            "advantage_count_by_position",
            s.advantage_count_by_position.into_pyarray(py),
        )?;
        d.set_item("recent", summary_dict(py, &s.recent)?)?;
        Ok(d)
    }

    /// Sends what the Rerun sink buffered; False where it could not.
    fn flush(&mut self) -> bool {
        #[cfg(feature = "rerun")]
        if let Some(s) = &mut self.sink {
            return s.flush();
        }
        true
    }
}

#[pymodule]
fn _pgae(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(gae_table, m)?)?;
    m.add_function(wrap_pyfunction!(rollout_gae, m)?)?;
    m.add_class::<PyBiasProbe>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
