//! The `Mdp` class: a validated, immutable MDP owned by Rust (build once, solve many).

use std::sync::Arc;

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use apmdp_core::{collect_with_stop, Mdp, Transitions};

use crate::errors::{argument_error, interrupted, model_error, solve_error};
use crate::interrupt::detached;

/// A validated MDP held by the core.
#[pyclass(frozen, name = "Mdp", module = "apmdp._core")]
pub struct PyMdp {
    pub inner: Arc<Mdp>,
}

/// A successor table of either integer width.
#[derive(FromPyObject)]
pub enum Table<'py> {
    I64(PyReadonlyArray2<'py, i64>),
    I32(PyReadonlyArray2<'py, i32>),
}

/// A per-state mask as a slice: contiguous and of length `n`, else an argument error.
fn state_mask<'a>(
    py: Python<'_>,
    a: &'a PyReadonlyArray1<'_, bool>,
    name: &str,
    n: usize,
) -> PyResult<&'a [bool]> {
    let s = slice(py, a, name)?;
    if s.len() != n {
        return Err(argument_error(
            py,
            format!("{name} has length {}, expected {n}", s.len()),
        ));
    }
    Ok(s)
}

pub(crate) fn slice<'a, T: numpy::Element>(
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

    /// Builds a deterministic MDP from a successor table `int64[n_states, n_actions]` or
    /// `int32[n_states, n_actions]` (read in place, not converted).
    #[staticmethod]
    #[pyo3(signature = (table, cost=None))]
    fn from_successors(
        py: Python<'_>,
        table: Table<'_>,
        cost: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let cs = match &cost {
            Some(a) => Some(slice(py, a, "cost")?),
            None => None,
        };
        let bad = || argument_error(py, "table must be a contiguous 2-d array".into());
        let m = match &table {
            Table::I64(t) => {
                let (k, t) = (t.shape()[1], t.as_slice().map_err(|_| bad())?);
                detached(py, |stop| Mdp::from_successors_with_stop(k, t, cs, stop))?
            }
            Table::I32(t) => {
                let (k, t) = (t.shape()[1], t.as_slice().map_err(|_| bad())?);
                detached(py, |stop| Mdp::from_successors_with_stop(k, t, cs, stop))?
            }
        }
        .map_err(|e| model_error(py, e))?;
        Ok(PyMdp { inner: Arc::new(m) })
    }

    /// The states reachable from `start` through non-terminal states (`terminal`: none
    /// when `None`), terminals included but not expanded, as a mask.
    #[pyo3(signature = (start, terminal=None))]
    fn forward_reachable<'py>(
        &self,
        py: Python<'py>,
        start: usize,
        terminal: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let n = self.inner.n_states();
        if start >= n {
            return Err(argument_error(
                py,
                format!("start is {start}, out of range [0, {n})"),
            ));
        }
        let none;
        let term = match &terminal {
            Some(t) => state_mask(py, t, "terminal", n)?,
            None => {
                none = vec![false; n];
                &none[..]
            }
        };
        let core = &self.inner;
        let (seen, _) = detached(py, |stop| {
            apmdp_core::graph::forward_reachable(core, start, term, stop)
        })?
        .map_err(interrupted)?;
        Ok(PyArray1::from_vec(py, seen))
    }

    /// The states reaching a `target` state with positive probability moving only through
    /// `through` states (targets included), as a mask.
    fn backward_reachable<'py>(
        &self,
        py: Python<'py>,
        target: PyReadonlyArray1<'_, bool>,
        through: PyReadonlyArray1<'_, bool>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let n = self.inner.n_states();
        let t = state_mask(py, &target, "target", n)?;
        let a = state_mask(py, &through, "through", n)?;
        let core = &self.inner;
        let b = detached(py, |stop| {
            apmdp_core::graph::backward_reachable(core, t, a, stop)
        })?
        .map_err(interrupted)?;
        Ok(PyArray1::from_vec(py, b.seen))
    }

    /// Per position of a path of `(goal, stay)` edges, the states from which the rest of
    /// the path can be taken (`apmdp_core::completable`): `len(edges) + 1` masks.
    fn completable<'py>(
        &self,
        py: Python<'py>,
        edges: Vec<(PyReadonlyArray1<'py, bool>, PyReadonlyArray1<'py, bool>)>,
    ) -> PyResult<Vec<Bound<'py, PyArray1<bool>>>> {
        let n = self.inner.n_states();
        let mut slices: Vec<(&[bool], &[bool])> = Vec::with_capacity(edges.len());
        for (i, (g, s)) in edges.iter().enumerate() {
            slices.push((
                state_mask(py, g, &format!("edge {i}: goal"), n)?,
                state_mask(py, s, &format!("edge {i}: stay"), n)?,
            ));
        }
        let core = &self.inner;
        let out = detached(py, |stop| apmdp_core::completable(core, &slices, stop))?
            .map_err(|e| solve_error(py, e))?;
        Ok(out.into_iter().map(|m| PyArray1::from_vec(py, m)).collect())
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
    fn cost<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let core = &self.inner;
        let Some(c) = core.cost() else {
            return Ok(None);
        };
        let out = detached(py, |stop| collect_with_stop(c.len(), |i| c[i], stop))?;
        Ok(Some(PyArray1::from_vec(py, out.map_err(interrupted)?)))
    }

    /// The successor table `int64[n_states * n_actions]` of a deterministic MDP, else None.
    fn successors<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<i64>>>> {
        let Transitions::Deterministic { succ, .. } = self.inner.transitions() else {
            return Ok(None);
        };
        let out = detached(py, |stop| {
            collect_with_stop(succ.len(), |i| succ[i] as i64, stop)
        })?;
        Ok(Some(PyArray1::from_vec(py, out.map_err(interrupted)?)))
    }

    /// CSR arrays `(state_ptr, row_ptr, col, prob)` (for either storage).
    #[allow(clippy::type_complexity)]
    fn to_csr<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let n = self.inner.n_states();
        let arrays = detached(py, |stop| -> Result<_, apmdp_core::Interrupted> {
            Ok(match self.inner.transitions() {
                Transitions::Deterministic { n_actions, succ } => (
                    collect_with_stop(n + 1, |s| (s * n_actions) as i64, stop)?,
                    collect_with_stop(succ.len() + 1, |r| r as i64, stop)?,
                    collect_with_stop(succ.len(), |r| succ[r] as i64, stop)?,
                    collect_with_stop(succ.len(), |_| 1.0, stop)?,
                ),
                Transitions::Sparse {
                    state_ptr,
                    row_ptr,
                    col,
                    prob,
                } => (
                    collect_with_stop(state_ptr.len(), |i| state_ptr[i] as i64, stop)?,
                    collect_with_stop(row_ptr.len(), |i| row_ptr[i] as i64, stop)?,
                    collect_with_stop(col.len(), |i| col[i] as i64, stop)?,
                    collect_with_stop(prob.len(), |i| prob[i], stop)?,
                ),
            })
        })?;
        let (sp, rp, col, prob) = arrays.map_err(interrupted)?;
        Ok((
            PyArray1::from_vec(py, sp),
            PyArray1::from_vec(py, rp),
            PyArray1::from_vec(py, col),
            PyArray1::from_vec(py, prob),
        ))
    }
}
