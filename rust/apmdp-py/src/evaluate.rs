//! `evaluate_policy`: a policy's exact success probability and expected steps on the
//! product of a world with an automaton (`apmdp_core::evaluate_policy`), in one call.

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use apmdp_core::EvaluateError;

use crate::errors::{argument_error, model_error, solve_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;
use crate::product::{automaton, contiguous};

/// The result of `evaluate_policy` (`apmdp_core::Evaluation`).
#[pyclass(frozen, name = "Evaluation", module = "apmdp._core")]
pub struct PyEvaluation {
    /// Probability of completing the task: exactly 1.0 when every execution does.
    #[pyo3(get)]
    success_probability: f64,
    /// Expected steps when the probability is 1, else `None`.
    #[pyo3(get)]
    expected_steps: Option<f64>,
    /// Product states the policy's chain reaches from the start.
    #[pyo3(get)]
    chain_states: usize,
    /// Sweeps of the chain's solves.
    #[pyo3(get)]
    sweeps: u64,
    /// Bellman updates of single states of the chain's solves.
    #[pyo3(get)]
    backups: u64,
}

/// Evaluates `policy` (`int8[n_q, n_states]`, the row index per automaton state and world
/// state, -1 for none) from `start`; `apmdp.plan.evaluate` documents the semantics.
#[pyfunction]
#[pyo3(signature = (world, letter_of_state, delta, q0, accepting, rejecting, policy, start))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate_policy(
    py: Python<'_>,
    world: &PyMdp,
    letter_of_state: PyReadonlyArray1<'_, i64>,
    delta: PyReadonlyArray2<'_, i64>,
    q0: usize,
    accepting: PyReadonlyArray1<'_, bool>,
    rejecting: PyReadonlyArray1<'_, bool>,
    policy: PyReadonlyArray2<'_, i8>,
    start: usize,
) -> PyResult<PyEvaluation> {
    let letters = contiguous(py, &letter_of_state, "letter_of_state")?;
    let aut = automaton(py, &delta, q0, &accepting, &rejecting)?;
    let n_q = delta.shape()[0];
    if policy.shape()[0] != n_q {
        return Err(argument_error(
            py,
            format!(
                "policy has {} rows, expected one per automaton state ({n_q})",
                policy.shape()[0]
            ),
        ));
    }
    let table = contiguous(py, &policy, "policy")?;
    let w = &world.inner;
    let value = detached(py, |stop| {
        apmdp_core::evaluate_policy(w, letters, &aut, table, start, stop)
    })?
    .map_err(|e| match e {
        EvaluateError::Model(m) => model_error(py, m),
        EvaluateError::Solve(s) => solve_error(py, s),
        other => argument_error(py, other.to_string()),
    })?;
    Ok(PyEvaluation {
        success_probability: value.success_probability,
        expected_steps: value.expected_steps,
        chain_states: value.chain_states,
        sweeps: value.sweeps,
        backups: value.backups,
    })
}
