//! Mapping of core errors onto `apmdp.errors`.

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// A Python exception of class `name` from `apmdp.errors` with `msg`.
pub fn apmdp_error(py: Python<'_>, name: &str, msg: String) -> PyErr {
    match py.import("apmdp.errors").and_then(|m| m.getattr(name)) {
        Ok(cls) => match cls.cast_into::<PyType>() {
            Ok(t) => PyErr::from_type(t, msg),
            Err(_) => pyo3::exceptions::PyValueError::new_err(msg),
        },
        Err(_) => pyo3::exceptions::PyValueError::new_err(msg),
    }
}

/// `InvalidModelError(e)`; `MemoryError` when the result could not be allocated,
/// `KeyboardInterrupt` when the stop flag ended the call.
pub fn model_error(py: Python<'_>, e: apmdp_core::ModelError) -> PyErr {
    match e {
        apmdp_core::ModelError::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
        apmdp_core::ModelError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        _ => apmdp_error(py, "InvalidModelError", e.to_string()),
    }
}

/// `InvalidArgumentError(e)` (`InvalidModelError` for costs the objective cannot use,
/// `KeyboardInterrupt` when the stop flag ended the call).
pub fn solve_error(py: Python<'_>, e: apmdp_core::SolveError) -> PyErr {
    let cls = match e.innermost() {
        apmdp_core::SolveError::Interrupted => return PyKeyboardInterrupt::new_err(e.to_string()),
        apmdp_core::SolveError::NonPositiveCost { .. } => "InvalidModelError",
        _ => "InvalidArgumentError",
    };
    apmdp_error(py, cls, e.to_string())
}

/// `KeyboardInterrupt` for a call the stop flag ended.
pub fn interrupted(_: apmdp_core::Interrupted) -> PyErr {
    PyKeyboardInterrupt::new_err("interrupted")
}

/// `InvalidArgumentError(msg)`.
pub fn argument_error(py: Python<'_>, msg: String) -> PyErr {
    apmdp_error(py, "InvalidArgumentError", msg)
}
