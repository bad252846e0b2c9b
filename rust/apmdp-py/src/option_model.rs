//! `option_models`: the models of many options (a block of states toward a neighbouring
//! block) in one call into the core (`apmdp_core::option_models`).

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use apmdp_core::{OptionError, OptionModel};

use crate::errors::{argument_error, solve_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;

/// One option's model (`apmdp_core::OptionModel`): per block state arrays aligned with
/// `cells`, the exit distribution from the uniform distribution over `entry`.
#[pyclass(frozen, name = "OptionModel", module = "apmdp._core")]
pub struct PyOptionModel {
    /// The block's states, ascending.
    #[pyo3(get)]
    cells: Py<PyArray1<i64>>,
    /// The option's action (row index within the state); -1 where `toward` is unreachable.
    #[pyo3(get)]
    action: Py<PyArray1<i32>>,
    /// Expected steps until the option ends (+inf where `action` is -1).
    #[pyo3(get)]
    steps: Py<PyArray1<f64>>,
    /// Maximal probability of leaving into `toward`.
    #[pyo3(get)]
    p_target: Py<PyArray1<f64>>,
    /// Block states that a row of a state outside the block reaches, ascending.
    #[pyo3(get)]
    entry: Py<PyArray1<i64>>,
    /// States outside the block where the option ends, ascending.
    #[pyo3(get)]
    exit_cells: Py<PyArray1<i64>>,
    /// Their probabilities.
    #[pyo3(get)]
    exit_probs: Py<PyArray1<f64>>,
    /// Probability of reaching a block state without an action.
    #[pyo3(get)]
    p_stuck: f64,
    /// Probability mass left inside when the propagation stopped.
    #[pyo3(get)]
    p_unfinished: f64,
    /// Expected steps until the option ends, from the start distribution.
    #[pyo3(get)]
    mean_steps: f64,
    #[pyo3(get)]
    sweeps: u64,
    #[pyo3(get)]
    backups: u64,
}

impl PyOptionModel {
    fn new(py: Python<'_>, m: OptionModel) -> Self {
        PyOptionModel {
            cells: PyArray1::from_vec(py, m.cells).unbind(),
            action: PyArray1::from_vec(py, m.action).unbind(),
            steps: PyArray1::from_vec(py, m.steps).unbind(),
            p_target: PyArray1::from_vec(py, m.p_target).unbind(),
            entry: PyArray1::from_vec(py, m.entry).unbind(),
            exit_cells: PyArray1::from_vec(py, m.exit_cells).unbind(),
            exit_probs: PyArray1::from_vec(py, m.exit_probs).unbind(),
            p_stuck: m.p_stuck,
            p_unfinished: m.p_unfinished,
            mean_steps: m.mean_steps,
            sweeps: m.sweeps,
            backups: m.backups,
        }
    }
}

/// The models of `options` (`int64[k, 2]`, rows `(block, toward)`) with `block_of`
/// (`int32[n_states]`, a block id per state), in order; see `apmdp_core::option_model`.
#[pyfunction]
#[pyo3(signature = (mdp, block_of, options))]
pub fn option_models(
    py: Python<'_>,
    mdp: &PyMdp,
    block_of: PyReadonlyArray1<'_, i32>,
    options: PyReadonlyArray2<'_, i64>,
) -> PyResult<Vec<PyOptionModel>> {
    let blocks = block_of
        .as_slice()
        .map_err(|_| argument_error(py, "block_of must be a contiguous 1-d array".into()))?;
    if options.shape()[1] != 2 {
        return Err(argument_error(
            py,
            format!(
                "options has shape {:?}, expected (k, 2): rows (block, toward)",
                options.shape()
            ),
        ));
    }
    let flat = options
        .as_slice()
        .map_err(|_| argument_error(py, "options must be a contiguous array".into()))?;
    let pairs: Vec<[i64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let core = &mdp.inner;
    let models = detached(py, |stop| {
        apmdp_core::option_models(core, blocks, &pairs, stop)
    })?
    .map_err(|e| match e {
        OptionError::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
        OptionError::Solve { index, source } => solve_error(py, source.at("option", index)),
        other => argument_error(py, other.to_string()),
    })?;
    Ok(models
        .into_iter()
        .map(|m| PyOptionModel::new(py, m))
        .collect())
}
