//! The `apmdp._core` extension module: a thin layer over `apmdp-core`.
//!
//! Each binding extracts and checks its arguments, calls the core through
//! [`interrupt::detached`] (GIL released, Ctrl-C polled through the core's cooperative stop
//! flag) and converts the result back.
use pyo3::prelude::*;

mod errors;
mod evaluate;
mod interrupt;
mod mdp;
mod option_model;
mod product;
mod slip;
mod smdp;
mod solve;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", apmdp_core::VERSION)?;
    m.add_class::<mdp::PyMdp>()?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve::extract_plan, m)?)?;
    m.add_function(wrap_pyfunction!(solve::reach, m)?)?;
    m.add_function(wrap_pyfunction!(solve::reach_chain, m)?)?;
    m.add_function(wrap_pyfunction!(solve::options, m)?)?;
    m.add_class::<solve::PyOptions>()?;
    m.add_class::<solve::PySolution>()?;
    m.add_class::<solve::PyReach>()?;
    m.add_class::<solve::PyChain>()?;
    m.add_class::<product::PyProduct>()?;
    m.add_function(wrap_pyfunction!(option_model::option_models, m)?)?;
    m.add_class::<option_model::PyOptionModel>()?;
    m.add_function(wrap_pyfunction!(smdp::semi_mdp, m)?)?;
    m.add_function(wrap_pyfunction!(slip::slip_csr, m)?)?;
    let names = |kinds: &[apmdp_core::ObjectiveKind]| -> Vec<&'static str> {
        kinds.iter().map(|k| k.name()).collect()
    };
    let all = pyo3::types::PyTuple::new(m.py(), names(&apmdp_core::ObjectiveKind::ALL))?;
    let planner = pyo3::types::PyTuple::new(m.py(), names(&apmdp_core::ObjectiveKind::PLANNER))?;
    m.add("OBJECTIVES", all)?;
    m.add("PLANNER_OBJECTIVES", planner)?;
    m.add("PAPER_GAMMA", apmdp_core::PAPER_GAMMA)?;
    m.add("PAPER_GOAL_REWARD", apmdp_core::PAPER_GOAL_REWARD)?;
    m.add("PAPER_STAY_REWARD", apmdp_core::PAPER_STAY_REWARD)?;
    m.add("PAPER_FAIL_REWARD", apmdp_core::PAPER_FAIL_REWARD)?;
    m.add("MAX_THREADS", apmdp_core::MAX_THREADS)?;
    m.add(
        "DEFAULT_MAX_PRODUCT_STATES",
        apmdp_core::DEFAULT_MAX_PRODUCT_STATES,
    )?;
    m.add_function(wrap_pyfunction!(product::build_product, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate_policy, m)?)?;
    m.add_class::<evaluate::PyEvaluation>()?;
    m.add_function(wrap_pyfunction!(interrupt::set_poll_hook, m)?)?;
    Ok(())
}
