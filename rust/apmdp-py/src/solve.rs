//! `solve` and `extract_plan`: extract, release the GIL, call the core, convert back.

use std::time::Duration;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use apmdp_core::{Init, Method, Objective, Options, Order, Problem, Status};

use crate::errors::{argument_error, interrupted, solve_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;

/// The raw result tuple of `solve` (see `_core.pyi`).
type RawSolution<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i32>>,
    u64,
    u64,
    u64,
    f64,
    &'static str,
    usize,
    usize,
    Option<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, bool)>,
);

fn opt_slice<'a, T: numpy::Element>(
    py: Python<'_>,
    a: &'a Option<PyReadonlyArray1<'_, T>>,
    name: &str,
) -> PyResult<Option<&'a [T]>> {
    match a {
        None => Ok(None),
        Some(a) => a
            .as_slice()
            .map(Some)
            .map_err(|_| argument_error(py, format!("{name} must be a contiguous 1-d array"))),
    }
}

/// A per-state array as a slice: contiguous and of length `n`, else an argument error.
fn state_slice<'a, T: numpy::Element>(
    py: Python<'_>,
    a: &'a PyReadonlyArray1<'_, T>,
    name: &str,
    n: usize,
) -> PyResult<&'a [T]> {
    let s = a
        .as_slice()
        .map_err(|_| argument_error(py, format!("{name} must be a contiguous 1-d array")))?;
    if s.len() != n {
        return Err(argument_error(
            py,
            format!("{name} has length {}, expected {n}", s.len()),
        ));
    }
    Ok(s)
}

/// A start state index in `[0, n)`, else an argument error.
fn check_start(py: Python<'_>, start: usize, n: usize) -> PyResult<()> {
    if start >= n {
        return Err(argument_error(
            py,
            format!("start is {start}, out of range [0, {n})"),
        ));
    }
    Ok(())
}

/// Solves an MDP; the Python wrapper `apmdp.solve` documents every argument.
#[pyfunction]
#[pyo3(signature = (
    mdp, objective, *, target=None, avoid=None, start=None, gamma=0.99, row_reward=None,
    arrival_reward=None, tol=1e-10, max_sweeps=1_000_000, method="gauss-seidel", order="auto",
    order_array=None, v0=0.0, v0_array=None, auto_v0=true, n_threads=0, parallel_threshold=100_000,
    time_limit=None, max_plan_steps=100, reorder_threshold=65536
))]
#[allow(clippy::too_many_arguments)]
pub fn solve<'py>(
    py: Python<'py>,
    mdp: &PyMdp,
    objective: &str,
    target: Option<PyReadonlyArray1<'_, bool>>,
    avoid: Option<PyReadonlyArray1<'_, bool>>,
    start: Option<usize>,
    gamma: f64,
    row_reward: Option<PyReadonlyArray1<'_, f64>>,
    arrival_reward: Option<PyReadonlyArray1<'_, f64>>,
    tol: f64,
    max_sweeps: u64,
    method: &str,
    order: &str,
    order_array: Option<PyReadonlyArray1<'_, i64>>,
    v0: f64,
    v0_array: Option<PyReadonlyArray1<'_, f64>>,
    auto_v0: bool,
    n_threads: usize,
    parallel_threshold: usize,
    time_limit: Option<f64>,
    max_plan_steps: usize,
    reorder_threshold: usize,
) -> PyResult<RawSolution<'py>> {
    let target_s = opt_slice(py, &target, "target")?;
    let avoid_s = opt_slice(py, &avoid, "avoid")?;
    let rr = opt_slice(py, &row_reward, "row_reward")?;
    let ar = opt_slice(py, &arrival_reward, "arrival_reward")?;
    let oa = opt_slice(py, &order_array, "order")?;
    let va = opt_slice(py, &v0_array, "v0")?;
    let obj = match objective {
        "min-cost" => Objective::MinCost,
        "max-prob" => Objective::MaxProb,
        "discounted" => Objective::Discounted {
            gamma,
            row_reward: rr,
            arrival_reward: ar,
        },
        other => {
            return Err(argument_error(
                py,
                format!("objective is {other:?}, expected 'min-cost', 'max-prob' or 'discounted'"),
            ))
        }
    };
    let method = match method {
        "gauss-seidel" => Method::GaussSeidel,
        "jacobi" => Method::Jacobi,
        other => {
            return Err(argument_error(
                py,
                format!("method is {other:?}, expected 'gauss-seidel' or 'jacobi'"),
            ))
        }
    };
    let order = match (order, oa) {
        (_, Some(a)) => Order::Explicit(a),
        ("auto", None) => Order::Auto,
        ("index", None) => Order::Index,
        ("bfs", None) => Order::Bfs,
        ("reverse-bfs", None) => Order::ReverseBfs,
        (other, None) => {
            return Err(argument_error(
                py,
                format!(
                "order is {other:?}, expected 'auto', 'index', 'bfs', 'reverse-bfs' or an array"
            ),
            ))
        }
    };
    let time_limit = match time_limit {
        None => None,
        // A limit beyond what a Duration holds (or +inf) is no limit.
        Some(t) if t >= 0.0 => Duration::try_from_secs_f64(t).ok(),
        Some(t) => {
            return Err(argument_error(
                py,
                format!("time_limit is {t}, expected a number >= 0 (seconds)"),
            ))
        }
    };
    let opts = Options {
        tol,
        max_sweeps,
        method,
        order,
        init: match va {
            Some(a) => Init::Array(a),
            None if auto_v0 => Init::Auto,
            None => Init::Const(v0),
        },
        n_threads,
        parallel_threshold,
        time_limit,
        max_plan_steps,
        reorder_threshold,
    };
    let problem = Problem {
        target: target_s,
        avoid: avoid_s,
        start,
    };
    let core = &mdp.inner;
    let sol = detached(py, |stop| {
        apmdp_core::solve(core, obj, &problem, &opts, stop)
    })?
    .map_err(|e| solve_error(py, e))?;
    let status = match sol.status {
        Status::Converged => "converged",
        Status::SweepCap => "sweep_cap",
        Status::Interrupted => "interrupted",
    };
    let plan = sol.plan.map(|p| {
        (
            PyArray1::from_vec(py, p.states.iter().map(|&x| x as i64).collect()),
            PyArray1::from_vec(py, p.actions.iter().map(|&x| x as i64).collect()),
            p.reached,
        )
    });
    Ok((
        PyArray1::from_vec(py, sol.values),
        PyArray1::from_vec(py, sol.policy),
        sol.sweeps,
        sol.backups,
        sol.backups_paper,
        sol.residual,
        status,
        sol.n_considered,
        sol.n_updated,
        plan,
    ))
}

/// The most likely execution of `policy` from `start` until a `stop` state or the cap.
#[pyfunction]
#[pyo3(signature = (mdp, policy, start, stop, *, max_steps=100))]
#[allow(clippy::type_complexity)]
pub fn extract_plan<'py>(
    py: Python<'py>,
    mdp: &PyMdp,
    policy: PyReadonlyArray1<'_, i32>,
    start: usize,
    stop: PyReadonlyArray1<'_, bool>,
    max_steps: usize,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, bool)> {
    let n = mdp.inner.n_states();
    let pol = state_slice(py, &policy, "policy", n)?;
    let st = state_slice(py, &stop, "stop", n)?;
    check_start(py, start, n)?;
    let core = &mdp.inner;
    let p = detached(py, |stop| {
        apmdp_core::extract_plan_with_stop(core, pol, start, st, max_steps, stop)
    })?
    .map_err(interrupted)?;
    Ok((
        PyArray1::from_vec(py, p.states.iter().map(|&x| x as i64).collect()),
        PyArray1::from_vec(py, p.actions.iter().map(|&x| x as i64).collect()),
        p.reached,
    ))
}

/// The raw result tuple of `reach` (see `_core.pyi`).
type RawReach<'py> = (
    f64,
    u64,
    u64,
    u64,
    bool,
    usize,
    Option<(Vec<usize>, Vec<usize>, bool)>,
    Option<Bound<'py, PyArray1<i32>>>,
);

/// The planners' solve: default options of `solve` with a start, only what they use back.
///
/// `paper` is `(goal, stay, fail)`: the discounted objective with those arrival rewards and
/// BFS order (`objective='paper'` of `apmdp.solve`); `None` is min-cost. Returns the start's
/// value, sweeps, backups, paper backups, whether it converged, considered states, the plan
/// as lists and, with `want_policy`, the policy.
#[pyfunction]
#[pyo3(signature = (
    mdp, target, avoid, start, *, paper, gamma, tol, max_sweeps, max_plan_steps, want_policy
))]
#[allow(clippy::too_many_arguments)]
pub fn reach<'py>(
    py: Python<'py>,
    mdp: &PyMdp,
    target: PyReadonlyArray1<'_, bool>,
    avoid: PyReadonlyArray1<'_, bool>,
    start: usize,
    paper: Option<(f64, f64, f64)>,
    gamma: f64,
    tol: f64,
    max_sweeps: u64,
    max_plan_steps: usize,
    want_policy: bool,
) -> PyResult<RawReach<'py>> {
    let n = mdp.inner.n_states();
    let tgt = state_slice(py, &target, "target", n)?;
    let avd = state_slice(py, &avoid, "avoid", n)?;
    check_start(py, start, n)?;
    let core = &mdp.inner;
    let result = detached(py, |stop| {
        let problem = Problem {
            target: Some(tgt),
            avoid: Some(avd),
            start: Some(start),
        };
        let mut opts = Options {
            tol,
            max_sweeps,
            method: Method::GaussSeidel,
            order: Order::Auto,
            init: Init::Auto,
            n_threads: 0,
            parallel_threshold: 100_000,
            time_limit: None,
            max_plan_steps,
            reorder_threshold: 65536,
        };
        match paper {
            None => apmdp_core::solve(core, Objective::MinCost, &problem, &opts, stop),
            Some((goal, stay, fail)) => {
                let arrival: Vec<f64> = tgt
                    .iter()
                    .zip(avd)
                    .map(|(&t, &a)| {
                        if t {
                            goal
                        } else if a {
                            fail
                        } else {
                            stay
                        }
                    })
                    .collect();
                opts.order = Order::Bfs;
                let obj = Objective::Discounted {
                    gamma,
                    row_reward: None,
                    arrival_reward: Some(&arrival),
                };
                apmdp_core::solve(core, obj, &problem, &opts, stop)
            }
        }
    })?;
    let sol = result.map_err(|e| solve_error(py, e))?;
    let value = sol.values[start];
    let policy = if want_policy {
        Some(PyArray1::from_vec(py, sol.policy))
    } else {
        None
    };
    Ok((
        value,
        sol.sweeps,
        sol.backups,
        sol.backups_paper,
        matches!(sol.status, Status::Converged),
        sol.n_considered,
        sol.plan.map(|p| (p.states, p.actions, p.reached)),
        policy,
    ))
}
