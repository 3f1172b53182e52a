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

mod args;
mod probe;
mod rollout;
mod table;
use args::*;
use probe::PyBiasProbe;

#[pymodule]
fn _pgae(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(table::gae_table, m)?)?;
    m.add_function(wrap_pyfunction!(rollout::rollout_gae, m)?)?;
    m.add_class::<PyBiasProbe>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
