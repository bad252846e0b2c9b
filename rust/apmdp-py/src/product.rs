//! `build_product`: the reachable product of a world MDP with a deterministic automaton.

use std::sync::Arc;

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use apmdp_core::{Automaton, Product};

use crate::errors::{argument_error, model_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;

/// The result of `build_product` (see `apmdp.Product`).
#[pyclass(frozen, name = "Product", module = "apmdp._core")]
pub struct PyProduct {
    /// The product MDP.
    #[pyo3(get)]
    mdp: Py<PyMdp>,
    /// World state of each product state.
    #[pyo3(get)]
    state: Py<PyArray1<u32>>,
    /// Automaton state of each product state.
    #[pyo3(get)]
    q: Py<PyArray1<u32>>,
    /// Product states whose automaton state is accepting.
    #[pyo3(get)]
    accepting: Py<PyArray1<bool>>,
    /// Product states whose automaton state is rejecting.
    #[pyo3(get)]
    rejecting: Py<PyArray1<bool>>,
}

/// Builds the product; `apmdp.build_product` documents the arguments.
#[pyfunction]
#[pyo3(signature = (world, letter_of_state, delta, q0, accepting, rejecting, start, *, max_states=None))]
#[allow(clippy::too_many_arguments)]
pub fn build_product(
    py: Python<'_>,
    world: &PyMdp,
    letter_of_state: PyReadonlyArray1<'_, i64>,
    delta: PyReadonlyArray2<'_, i64>,
    q0: usize,
    accepting: PyReadonlyArray1<'_, bool>,
    rejecting: PyReadonlyArray1<'_, bool>,
    start: usize,
    max_states: Option<usize>,
) -> PyResult<PyProduct> {
    let max_states = max_states.unwrap_or(apmdp_core::DEFAULT_MAX_PRODUCT_STATES);
    let contiguous = |name: &str| argument_error(py, format!("{name} must be a contiguous array"));
    let letters = letter_of_state
        .as_slice()
        .map_err(|_| contiguous("letter_of_state"))?;
    let n_letters = delta.shape()[1];
    let d = delta.as_slice().map_err(|_| contiguous("delta"))?;
    let acc = accepting.as_slice().map_err(|_| contiguous("accepting"))?;
    let rej = rejecting.as_slice().map_err(|_| contiguous("rejecting"))?;
    let aut = Automaton {
        delta: d,
        n_letters,
        q0,
        accepting: acc,
        rejecting: rej,
    };
    let w = &world.inner;
    let product: Product = detached(py, |stop| {
        apmdp_core::build_product(w, letters, &aut, start, max_states, stop)
    })?
    .map_err(|e| model_error(py, e))?;
    // The core's arrays become numpy arrays without a copy (ids fit in 32 bits).
    let mdp = PyMdp {
        inner: Arc::new(product.mdp),
    };
    Ok(PyProduct {
        mdp: Py::new(py, mdp)?,
        state: PyArray1::from_vec(py, product.state).unbind(),
        q: PyArray1::from_vec(py, product.q).unbind(),
        accepting: PyArray1::from_vec(py, product.accepting).unbind(),
        rejecting: PyArray1::from_vec(py, product.rejecting).unbind(),
    })
}
