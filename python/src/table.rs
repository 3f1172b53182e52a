//! `gae_table`: every estimator of `pgae gae` on one table of steps.

use super::*;

/// The `pgae gae` table for each column: see `pgae.gae`.
#[pyfunction]
#[pyo3(signature = (reward, value, next_value, terminated, truncated, gamma, lam, horizon, partial, bootstrap))]
#[allow(clippy::too_many_arguments)]
pub(super) fn gae_table<'py>(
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
