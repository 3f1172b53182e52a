//! `rollout_gae`: partial GAE on a PPO rollout as CleanRL and SB3 keep it.

use super::*;

/// GAE in CleanRL's and SB3's rollout layout: see `pgae.truncated_gae`.
#[pyfunction]
#[pyo3(signature = (rewards, values, dones, last_value, last_done, gamma, lam, partial, terminated, truncated, next_values, bootstrap))]
#[allow(clippy::too_many_arguments)]
pub(super) fn rollout_gae<'py>(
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
pub(super) fn rollout_dict<'py>(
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
