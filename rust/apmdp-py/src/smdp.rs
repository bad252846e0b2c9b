//! `semi_mdp`: an automaton edge's hybrid semi-MDP over a world MDP, assembled in one
//! call into the core (`apmdp_core::semi_mdp`).

use std::sync::Arc;

use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use apmdp_core::{SemiMdpError, SemiMdpSpec};

use crate::errors::{apmdp_error, argument_error};
use crate::interrupt::detached;
use crate::mdp::{slice, PyMdp};

/// The semi-MDP over `world` (see `apmdp_core::smdp`): state 0 the target, 1 the
/// failure, `2..base` abstract states whose rows are `options` (their states
/// `option_state`; exits, probabilities and costs from the option table), then one state
/// per `expanded` world state with all its rows (`follows` -1) or the one it follows.
#[pyfunction]
#[pyo3(signature = (world, state_of, base, options, option_state, exit_ptr, exit_cells, exit_probs, mean_steps, expanded, follows))]
#[allow(clippy::too_many_arguments)]
pub fn semi_mdp(
    py: Python<'_>,
    world: &PyMdp,
    state_of: PyReadonlyArray1<'_, i32>,
    base: usize,
    options: PyReadonlyArray1<'_, i64>,
    option_state: PyReadonlyArray1<'_, i64>,
    exit_ptr: PyReadonlyArray1<'_, i64>,
    exit_cells: PyReadonlyArray1<'_, i64>,
    exit_probs: PyReadonlyArray1<'_, f64>,
    mean_steps: PyReadonlyArray1<'_, f64>,
    expanded: PyReadonlyArray1<'_, i64>,
    follows: PyReadonlyArray1<'_, i8>,
) -> PyResult<PyMdp> {
    let spec = SemiMdpSpec {
        state_of: slice(py, &state_of, "state_of")?,
        base,
        options: slice(py, &options, "options")?,
        option_state: slice(py, &option_state, "option_state")?,
        exit_ptr: slice(py, &exit_ptr, "exit_ptr")?,
        exit_cells: slice(py, &exit_cells, "exit_cells")?,
        exit_probs: slice(py, &exit_probs, "exit_probs")?,
        mean_steps: slice(py, &mean_steps, "mean_steps")?,
        expanded: slice(py, &expanded, "expanded")?,
        follows: slice(py, &follows, "follows")?,
    };
    let core = &world.inner;
    let m = detached(py, |stop| apmdp_core::semi_mdp(core, &spec, stop))?.map_err(|e| match e {
        SemiMdpError::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
        SemiMdpError::BadExit { .. }
        | SemiMdpError::ExitSum { .. }
        | SemiMdpError::BadCost { .. } => apmdp_error(py, "InvalidModelError", e.to_string()),
        other => argument_error(py, other.to_string()),
    })?;
    Ok(PyMdp { inner: Arc::new(m) })
}
