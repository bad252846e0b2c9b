//! The `apmdp._core` extension module: a thin layer over `apmdp-core`.
//!
//! Each binding extracts and checks its arguments, calls the core through
//! [`interrupt::detached`] (GIL released, Ctrl-C polled through the core's cooperative stop
//! flag) and converts the result back.
use pyo3::prelude::*;

mod errors;
mod interrupt;
mod mdp;
mod product;
mod solve;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", apmdp_core::VERSION)?;
    m.add_class::<mdp::PyMdp>()?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve::extract_plan, m)?)?;
    m.add_function(wrap_pyfunction!(solve::reach, m)?)?;
    m.add_function(wrap_pyfunction!(product::build_product, m)?)?;
    m.add_function(wrap_pyfunction!(interrupt::set_poll_hook, m)?)?;
    Ok(())
}
