//! `slip_csr`: a grid world's slip model as CSR rows, from its successor table, in one
//! call into the core (`apmdp_core::slip_csr`).

use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use apmdp_core::SlipError;

use crate::errors::argument_error;
use crate::interrupt::detached;

/// Rows `state * k + action` of the slip model of `succ` (`int32[n, k]`): the intended
/// move with probability `1 - slip`, each of the action's `alternatives` with `slip / m`;
/// outcomes in one state merged, zero ones dropped, successors ascending. Returns
/// `(indptr int64, indices int32, probs float64)`.
#[pyfunction]
#[pyo3(signature = (succ, alternatives, slip))]
#[allow(clippy::type_complexity)]
pub fn slip_csr<'py>(
    py: Python<'py>,
    succ: PyReadonlyArray2<'py, i32>,
    alternatives: Vec<Vec<usize>>,
    slip: f64,
) -> PyResult<(
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<f64>>,
)> {
    if succ.shape()[1] != alternatives.len() {
        return Err(argument_error(
            py,
            format!(
                "succ has {} columns, expected one per action ({} alternatives lists)",
                succ.shape()[1],
                alternatives.len()
            ),
        ));
    }
    let table = succ
        .as_slice()
        .map_err(|_| argument_error(py, "succ must be a contiguous 2-d array".into()))?;
    let csr = detached(py, |stop| {
        apmdp_core::slip_csr(table, &alternatives, slip, stop)
    })?
    .map_err(|e| match e {
        SlipError::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
        other => argument_error(py, other.to_string()),
    })?;
    Ok((
        PyArray1::from_vec(py, csr.indptr),
        PyArray1::from_vec(py, csr.indices),
        PyArray1::from_vec(py, csr.probs),
    ))
}
