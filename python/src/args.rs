//! The argument checks every binding shares: flags as bool or float32, shapes, contiguous
//! slices, and errors that name the argument and the index.

use super::*;

pub(super) type F32s<'py> = PyReadonlyArrayDyn<'py, f32>;
pub(super) type Flags<'py> = PyReadonlyArrayDyn<'py, bool>;

/// Episode-end flags as booleans, or as CleanRL keeps them (float32 0/1): read in one pass
/// without a conversion in Python.
#[derive(FromPyObject)]
pub(super) enum FlagArray<'py> {
    Bool(PyReadonlyArrayDyn<'py, bool>),
    F32(PyReadonlyArrayDyn<'py, f32>),
}

impl FlagArray<'_> {
    pub(super) fn shape(&self) -> Vec<usize> {
        match self {
            FlagArray::Bool(a) => a.shape().to_vec(),
            FlagArray::F32(a) => a.shape().to_vec(),
        }
    }

    /// Checks that every flag is 0 or 1, naming the first that is not.
    pub(super) fn check(&self, name: &str, cols: usize, two_d: bool) -> PyResult<()> {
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
    pub(super) fn copy_into(
        &self,
        name: &str,
        out: &mut [bool],
        cols: usize,
        two_d: bool,
    ) -> PyResult<()> {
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

pub(super) fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// `(T,)` → (T, 1); `(T, N)` → (T, N).
pub(super) fn rows_cols(name: &str, shape: &[usize]) -> PyResult<(usize, usize)> {
    match shape {
        [t] => Ok((*t, 1)),
        [t, n] => Ok((*t, *n)),
        _ => Err(value_error(format!(
            "`{name}` must be 1-D (T,) or 2-D (T, N) time-major, got shape {shape:?}"
        ))),
    }
}

pub(super) fn same_shape(name: &str, got: &[usize], like: &str, want: &[usize]) -> PyResult<()> {
    if got != want {
        return Err(value_error(format!(
            "`{name}` has shape {got:?}, expected {want:?} (the shape of `{like}`)"
        )));
    }
    Ok(())
}

pub(super) fn slice<'a, T: numpy::Element>(
    name: &str,
    a: &'a PyReadonlyArrayDyn<'_, T>,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| value_error(format!("`{name}` must be C-contiguous")))
}

/// A flat index of a `(T, N)` array as Python writes it.
pub(super) fn index_text(flat: usize, cols: usize, two_d: bool) -> String {
    if two_d {
        format!("[{}, {}]", flat / cols, flat % cols)
    } else {
        format!("[{flat}]")
    }
}

/// pgae's error in the words of the Python API (argument names as in the signature).
pub(super) fn gae_error(
    e: GaeError,
    cols: usize,
    two_d: bool,
    arg: &dyn Fn(&str) -> String,
) -> PyErr {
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

pub(super) fn params(gamma: f32, lam: f32, bootstrap: &str) -> PyResult<GaeParams> {
    let b: Bootstrap = bootstrap
        .parse()
        .map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))?;
    GaeParams::new(gamma, lam, b).map_err(|e| gae_error(e, 1, false, &|s| s.to_string()))
}

pub(super) fn nan_if_none(x: Option<f32>) -> f32 {
    x.unwrap_or(f32::NAN)
}
