//! `build_product`: the reachable product of a world MDP with a deterministic automaton.

use std::sync::Arc;

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use apmdp_core::{Automaton, Product};

use crate::errors::{argument_error, model_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;

type RawProduct<'py> = (
    PyMdp,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
);

/// Builds the product; `apmdp.build_product` documents the arguments.
#[pyfunction]
#[pyo3(signature = (world, letter_of_state, delta, q0, accepting, rejecting, start, *, max_states=None))]
#[allow(clippy::too_many_arguments)]
pub fn build_product<'py>(
    py: Python<'py>,
    world: &PyMdp,
    letter_of_state: PyReadonlyArray1<'_, i64>,
    delta: PyReadonlyArray2<'_, i64>,
    q0: usize,
    accepting: PyReadonlyArray1<'_, bool>,
    rejecting: PyReadonlyArray1<'_, bool>,
    start: usize,
    max_states: Option<usize>,
) -> PyResult<RawProduct<'py>> {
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
    Ok((
        PyMdp {
            inner: Arc::new(product.mdp),
        },
        PyArray1::from_vec(py, product.state),
        PyArray1::from_vec(py, product.q),
        PyArray1::from_vec(py, product.accepting),
        PyArray1::from_vec(py, product.rejecting),
    ))
}
