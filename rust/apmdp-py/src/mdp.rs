//! The `Mdp` class: a validated, immutable MDP owned by Rust (build once, solve many).

use std::sync::Arc;

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use apmdp_core::{Mdp, Transitions};

use crate::errors::{argument_error, model_error};
use crate::interrupt::detached;

/// A validated MDP held by the core.
#[pyclass(frozen, name = "Mdp", module = "apmdp._core")]
pub struct PyMdp {
    pub inner: Arc<Mdp>,
}

fn slice<'a, T: numpy::Element>(
    py: Python<'_>,
    a: &'a PyReadonlyArray1<'_, T>,
    name: &str,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| argument_error(py, format!("{name} must be a contiguous 1-d array")))
}

#[pymethods]
impl PyMdp {
    /// Builds an MDP from CSR arrays (see `apmdp.MDP`).
    #[staticmethod]
    #[pyo3(signature = (state_ptr, row_ptr, col, prob, cost=None))]
    fn from_csr(
        py: Python<'_>,
        state_ptr: PyReadonlyArray1<'_, i64>,
        row_ptr: PyReadonlyArray1<'_, i64>,
        col: PyReadonlyArray1<'_, i64>,
        prob: PyReadonlyArray1<'_, f64>,
        cost: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let sp = slice(py, &state_ptr, "state_ptr")?;
        let rp = slice(py, &row_ptr, "row_ptr")?;
        let c = slice(py, &col, "col")?;
        let p = slice(py, &prob, "prob")?;
        let cs = match &cost {
            Some(a) => Some(slice(py, a, "cost")?),
            None => None,
        };
        let m = detached(py, |stop| Mdp::from_csr_with_stop(sp, rp, c, p, cs, stop))?
            .map_err(|e| model_error(py, e))?;
        Ok(PyMdp { inner: Arc::new(m) })
    }

    /// Builds a deterministic MDP from a successor table `int64[n_states, n_actions]`.
    #[staticmethod]
    #[pyo3(signature = (table, cost=None))]
    fn from_successors(
        py: Python<'_>,
        table: PyReadonlyArray2<'_, i64>,
        cost: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let k = table.shape()[1];
        let t = table
            .as_slice()
            .map_err(|_| argument_error(py, "table must be a contiguous 2-d array".into()))?;
        let cs = match &cost {
            Some(a) => Some(slice(py, a, "cost")?),
            None => None,
        };
        let m = detached(py, |stop| Mdp::from_successors_with_stop(k, t, cs, stop))?
            .map_err(|e| model_error(py, e))?;
        Ok(PyMdp { inner: Arc::new(m) })
    }

    /// Number of states.
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }

    /// Number of state-action rows.
    #[getter]
    fn n_rows(&self) -> usize {
        self.inner.n_rows()
    }

    /// Number of stored successor entries.
    #[getter]
    fn n_entries(&self) -> usize {
        self.inner.n_entries()
    }

    /// Whether the MDP is a deterministic successor table.
    #[getter]
    fn is_deterministic(&self) -> bool {
        self.inner.is_deterministic()
    }

    /// Actions per state for a successor table, else None.
    #[getter]
    fn n_actions(&self) -> Option<usize> {
        match self.inner.transitions() {
            Transitions::Deterministic { n_actions, .. } => Some(*n_actions),
            Transitions::Sparse { .. } => None,
        }
    }

    /// The per-row costs, or None (one per row).
    fn cost<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.cost().map(|c| PyArray1::from_slice(py, c))
    }

    /// The successor table `int64[n_states * n_actions]` of a deterministic MDP, else None.
    fn successors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<i64>>> {
        match self.inner.transitions() {
            Transitions::Deterministic { succ, .. } => Some(PyArray1::from_vec(
                py,
                succ.iter().map(|&x| x as i64).collect(),
            )),
            Transitions::Sparse { .. } => None,
        }
    }

    /// CSR arrays `(state_ptr, row_ptr, col, prob)` (for either storage).
    #[allow(clippy::type_complexity)]
    fn to_csr<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    ) {
        let (sp, rp, col, prob): (Vec<i64>, Vec<i64>, Vec<i64>, Vec<f64>) =
            match self.inner.transitions() {
                Transitions::Deterministic { n_actions, succ } => (
                    (0..=self.inner.n_states())
                        .map(|s| (s * n_actions) as i64)
                        .collect(),
                    (0..=succ.len()).map(|r| r as i64).collect(),
                    succ.iter().map(|&x| x as i64).collect(),
                    vec![1.0; succ.len()],
                ),
                Transitions::Sparse {
                    state_ptr,
                    row_ptr,
                    col,
                    prob,
                } => (
                    state_ptr.iter().map(|&x| x as i64).collect(),
                    row_ptr.iter().map(|&x| x as i64).collect(),
                    col.iter().map(|&x| x as i64).collect(),
                    prob.clone(),
                ),
            };
        (
            PyArray1::from_vec(py, sp),
            PyArray1::from_vec(py, rp),
            PyArray1::from_vec(py, col),
            PyArray1::from_vec(py, prob),
        )
    }
}
