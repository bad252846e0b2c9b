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

/// The slice of a contiguous array; `InvalidArgumentError` naming `name` otherwise.
pub fn contiguous<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'_>,
    a: &'a numpy::PyReadonlyArray<'_, T, D>,
    name: &str,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| argument_error(py, format!("{name} must be a contiguous array")))
}

/// The core's automaton over the arrays of the Python arguments (`delta` is
/// `[n_q, n_letters]`).
pub fn automaton<'a>(
    py: Python<'_>,
    delta: &'a PyReadonlyArray2<'_, i64>,
    q0: usize,
    accepting: &'a PyReadonlyArray1<'_, bool>,
    rejecting: &'a PyReadonlyArray1<'_, bool>,
) -> PyResult<Automaton<'a>> {
    Ok(Automaton {
        delta: contiguous(py, delta, "delta")?,
        n_letters: delta.shape()[1],
        q0,
        accepting: contiguous(py, accepting, "accepting")?,
        rejecting: contiguous(py, rejecting, "rejecting")?,
    })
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
    let letters = contiguous(py, &letter_of_state, "letter_of_state")?;
    let aut = automaton(py, &delta, q0, &accepting, &rejecting)?;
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
