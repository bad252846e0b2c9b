//! `solve`, `reach`, `reach_chain` and `extract_plan`: extract, release the GIL, call the
//! core, convert back. Results are frozen classes with named attributes.

use std::time::Duration;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use apmdp_core::{
    ChainEnd, Hop, Init, Method, Objective, ObjectiveKind, Options, Order, Problem, Status,
};

use crate::errors::{argument_error, interrupted, solve_error};
use crate::interrupt::detached;
use crate::mdp::PyMdp;

/// The objective of a name (the one vocabulary: see `ObjectiveKind`), with the arrays of
/// `discounted`.
pub fn objective_kind(py: Python<'_>, name: &str) -> PyResult<ObjectiveKind> {
    ObjectiveKind::from_name(name).ok_or_else(|| {
        let names: Vec<String> = ObjectiveKind::ALL
            .iter()
            .map(|k| format!("'{}'", k.name()))
            .collect();
        argument_error(
            py,
            format!(
                "objective is '{name}', expected one of {}",
                names.join(", ")
            ),
        )
    })
}

/// A planner objective (`ObjectiveKind::PLANNER`) of a name.
fn planner_objective(py: Python<'_>, name: &str) -> PyResult<Objective<'static>> {
    let kind = objective_kind(py, name)?;
    match kind.objective() {
        Some(obj) if ObjectiveKind::PLANNER.contains(&kind) => Ok(obj),
        _ => {
            let names: Vec<String> = ObjectiveKind::PLANNER
                .iter()
                .map(|k| format!("'{}'", k.name()))
                .collect();
            Err(argument_error(
                py,
                format!(
                    "objective is '{name}', expected one of {} (the planners' objectives)",
                    names.join(", ")
                ),
            ))
        }
    }
}

/// A planner objective and the planners' options, with the plan cap when one is given.
fn planner_options(
    py: Python<'_>,
    objective: &str,
    max_plan_steps: Option<usize>,
) -> PyResult<(Objective<'static>, Options<'static>)> {
    let obj = planner_objective(py, objective)?;
    let mut opts = Options::planner(obj.kind());
    if let Some(cap) = max_plan_steps {
        opts.max_plan_steps = cap;
    }
    Ok((obj, opts))
}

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

/// A list of ints from state ids (plans are short: lists are what the planners use).
fn id_list<'py>(py: Python<'py>, ids: &[usize]) -> PyResult<Py<PyList>> {
    Ok(PyList::new(py, ids)?.unbind())
}

/// The options of one objective (`apmdp_core::Options::for_objective`, or `planner`).
#[pyclass(frozen, name = "Options", module = "apmdp._core")]
pub struct PyOptions {
    /// Tolerance (max |dV| of a sweep).
    #[pyo3(get)]
    tol: f64,
    /// Sweep cap.
    #[pyo3(get)]
    max_sweeps: u64,
    /// Discount factor of `paper` (and the default of `discounted`).
    #[pyo3(get)]
    gamma: f64,
    /// Update rule: "gauss-seidel" or "jacobi".
    #[pyo3(get)]
    method: &'static str,
    /// Sweep order name ("auto").
    #[pyo3(get)]
    order: &'static str,
    /// Step cap of extracted plans; `None`: the model's size.
    #[pyo3(get)]
    max_plan_steps: Option<usize>,
    /// Jacobi sweeps over at least this many states run in parallel.
    #[pyo3(get)]
    parallel_threshold: usize,
    /// Gauss-Seidel over at least this many states in a scattered order runs renumbered.
    #[pyo3(get)]
    reorder_threshold: usize,
    /// Worker threads (0: all cores).
    #[pyo3(get)]
    n_threads: usize,
    /// Whether `steps` also solves the states of probability strictly between 0 and 1
    /// (maximal probability first, then fewest steps: `Options::lexicographic`).
    #[pyo3(get)]
    lexicographic: bool,
}

/// The core's options for `objective` (`planner=True`: the planners' options).
#[pyfunction]
#[pyo3(signature = (objective, *, planner=false))]
pub fn options(py: Python<'_>, objective: &str, planner: bool) -> PyResult<PyOptions> {
    let kind = objective_kind(py, objective)?;
    let o = if planner {
        planner_objective(py, objective)?;
        Options::planner(kind)
    } else {
        Options::for_objective(kind)
    };
    Ok(PyOptions {
        tol: o.tol,
        max_sweeps: o.max_sweeps,
        gamma: apmdp_core::PAPER_GAMMA,
        method: match o.method {
            Method::GaussSeidel => "gauss-seidel",
            Method::Jacobi => "jacobi",
        },
        order: "auto",
        max_plan_steps: (o.max_plan_steps != usize::MAX).then_some(o.max_plan_steps),
        parallel_threshold: o.parallel_threshold,
        reorder_threshold: o.reorder_threshold,
        n_threads: o.n_threads,
        lexicographic: o.lexicographic,
    })
}

/// The result of `solve` (see `apmdp.SolveResult`).
#[pyclass(frozen, name = "Solution", module = "apmdp._core")]
pub struct PySolution {
    #[pyo3(get)]
    values: Py<PyArray1<f64>>,
    #[pyo3(get)]
    policy: Py<PyArray1<i32>>,
    #[pyo3(get)]
    sweeps: u64,
    #[pyo3(get)]
    backups: u64,
    #[pyo3(get)]
    backups_paper: u64,
    #[pyo3(get)]
    residual: f64,
    /// "converged", "sweep_cap" or "interrupted".
    #[pyo3(get)]
    status: &'static str,
    #[pyo3(get)]
    n_considered: usize,
    #[pyo3(get)]
    n_updated: usize,
    /// `(states, actions, reached)` with a start, else `None`.
    #[pyo3(get)]
    plan: Option<Py<PyTuple>>,
    /// Per-state maximal probability of reaching the target (lexicographic `steps` only).
    #[pyo3(get)]
    probability: Option<Py<PyArray1<f64>>>,
    /// Per-state expected steps until the run ends under the policy (lexicographic
    /// `steps` only).
    #[pyo3(get)]
    steps_to_end: Option<Py<PyArray1<f64>>>,
}

fn plan_tuple<'py>(py: Python<'py>, p: apmdp_core::Plan) -> PyResult<Py<PyTuple>> {
    let states = PyArray1::from_vec(py, p.states.iter().map(|&x| x as i64).collect());
    let actions = PyArray1::from_vec(py, p.actions.iter().map(|&x| x as i64).collect());
    Ok((states, actions, p.reached).into_pyobject(py)?.unbind())
}

/// Solves an MDP; the Python wrapper `apmdp.solve` documents every argument. `None`
/// options take the objective's defaults (`options(objective)`).
#[pyfunction]
#[pyo3(signature = (
    mdp, objective, *, target=None, avoid=None, start=None, gamma=None, row_reward=None,
    arrival_reward=None, tol=None, max_sweeps=None, method="gauss-seidel", order="auto",
    order_array=None, v0=None, v0_array=None, n_threads=0, parallel_threshold=None,
    time_limit=None, max_plan_steps=None, reorder_threshold=None, lexicographic=false
))]
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    mdp: &PyMdp,
    objective: &str,
    target: Option<PyReadonlyArray1<'_, bool>>,
    avoid: Option<PyReadonlyArray1<'_, bool>>,
    start: Option<usize>,
    gamma: Option<f64>,
    row_reward: Option<PyReadonlyArray1<'_, f64>>,
    arrival_reward: Option<PyReadonlyArray1<'_, f64>>,
    tol: Option<f64>,
    max_sweeps: Option<u64>,
    method: &str,
    order: &str,
    order_array: Option<PyReadonlyArray1<'_, i64>>,
    v0: Option<f64>,
    v0_array: Option<PyReadonlyArray1<'_, f64>>,
    n_threads: usize,
    parallel_threshold: Option<usize>,
    time_limit: Option<f64>,
    max_plan_steps: Option<usize>,
    reorder_threshold: Option<usize>,
    lexicographic: bool,
) -> PyResult<PySolution> {
    let target_s = opt_slice(py, &target, "target")?;
    let avoid_s = opt_slice(py, &avoid, "avoid")?;
    let rr = opt_slice(py, &row_reward, "row_reward")?;
    let ar = opt_slice(py, &arrival_reward, "arrival_reward")?;
    let oa = opt_slice(py, &order_array, "order")?;
    let va = opt_slice(py, &v0_array, "v0")?;
    let kind = objective_kind(py, objective)?;
    let obj = match kind.objective() {
        Some(o) => o,
        None => Objective::Discounted {
            gamma: gamma.unwrap_or(apmdp_core::PAPER_GAMMA),
            row_reward: rr,
            arrival_reward: ar,
        },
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
    let d = Options::for_objective(kind);
    let opts = Options {
        tol: tol.unwrap_or(d.tol),
        max_sweeps: max_sweeps.unwrap_or(d.max_sweeps),
        method,
        order,
        init: match (va, v0) {
            (Some(a), _) => Init::Array(a),
            (None, Some(x)) => Init::Const(x),
            (None, None) => Init::Auto,
        },
        n_threads,
        parallel_threshold: parallel_threshold.unwrap_or(d.parallel_threshold),
        time_limit,
        max_plan_steps: max_plan_steps.unwrap_or(d.max_plan_steps),
        reorder_threshold: reorder_threshold.unwrap_or(d.reorder_threshold),
        lexicographic,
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
    let plan = sol.plan.map(|p| plan_tuple(py, p)).transpose()?;
    Ok(PySolution {
        values: PyArray1::from_vec(py, sol.values).unbind(),
        policy: PyArray1::from_vec(py, sol.policy).unbind(),
        sweeps: sol.sweeps,
        backups: sol.backups,
        backups_paper: sol.backups_paper,
        residual: sol.residual,
        status,
        n_considered: sol.n_considered,
        n_updated: sol.n_updated,
        plan,
        probability: sol.probability.map(|p| PyArray1::from_vec(py, p).unbind()),
        steps_to_end: sol.steps_to_end.map(|t| PyArray1::from_vec(py, t).unbind()),
    })
}

/// The most likely execution of `policy` from `start` until a `stop` state or the cap.
#[pyfunction]
#[pyo3(signature = (mdp, policy, start, stop, *, max_steps=None))]
#[allow(clippy::type_complexity)]
pub fn extract_plan<'py>(
    py: Python<'py>,
    mdp: &PyMdp,
    policy: PyReadonlyArray1<'_, i32>,
    start: usize,
    stop: PyReadonlyArray1<'_, bool>,
    max_steps: Option<usize>,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, bool)> {
    let max_steps = max_steps.unwrap_or(Options::default().max_plan_steps);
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

/// The result of `reach`: what the planners use of one solve.
#[pyclass(frozen, name = "Reach", module = "apmdp._core")]
pub struct PyReach {
    /// The start state's value.
    #[pyo3(get)]
    value: f64,
    /// The start state's maximal probability of reaching the target (`steps`; NaN for
    /// `paper`, which does not compute it).
    #[pyo3(get)]
    probability: f64,
    #[pyo3(get)]
    sweeps: u64,
    #[pyo3(get)]
    backups: u64,
    #[pyo3(get)]
    backups_paper: u64,
    /// Whether the last sweep met the tolerance.
    #[pyo3(get)]
    converged: bool,
    #[pyo3(get)]
    n_considered: usize,
    /// The plan's states (a list), the start first.
    #[pyo3(get)]
    states: Py<PyList>,
    /// The plan's actions (a list).
    #[pyo3(get)]
    actions: Py<PyList>,
    /// Whether the plan ended in a target or avoid state (with `steps`, a target whenever
    /// `probability > 0`).
    #[pyo3(get)]
    reached: bool,
    /// The policy, with `want_policy`; else `None`.
    #[pyo3(get)]
    policy: Option<Py<PyArray1<i32>>>,
}

/// The planners' solve: `objective` ("steps" or "paper") with the planners' options
/// (`options(objective, planner=True)`), a start, and only what they use back.
#[pyfunction]
#[pyo3(signature = (mdp, target, avoid, start, objective, max_plan_steps=None, want_policy=false))]
#[allow(clippy::too_many_arguments)]
pub fn reach(
    py: Python<'_>,
    mdp: &PyMdp,
    target: PyReadonlyArray1<'_, bool>,
    avoid: PyReadonlyArray1<'_, bool>,
    start: usize,
    objective: &str,
    max_plan_steps: Option<usize>,
    want_policy: bool,
) -> PyResult<PyReach> {
    let n = mdp.inner.n_states();
    let tgt = state_slice(py, &target, "target", n)?;
    let avd = state_slice(py, &avoid, "avoid", n)?;
    check_start(py, start, n)?;
    let (obj, opts) = planner_options(py, objective, max_plan_steps)?;
    let core = &mdp.inner;
    let problem = Problem {
        target: Some(tgt),
        avoid: Some(avd),
        start: Some(start),
    };
    let sol = detached(py, |stop| {
        apmdp_core::solve(core, obj, &problem, &opts, stop)
    })?
    .map_err(|e| solve_error(py, e))?;
    let plan = sol.plan.unwrap_or(apmdp_core::Plan {
        states: vec![start],
        actions: vec![],
        reached: false,
    });
    let probability = sol.probability.as_ref().map_or(f64::NAN, |p| p[start]);
    Ok(PyReach {
        value: sol.values[start],
        probability,
        sweeps: sol.sweeps,
        backups: sol.backups,
        backups_paper: sol.backups_paper,
        converged: matches!(sol.status, Status::Converged),
        n_considered: sol.n_considered,
        states: id_list(py, &plan.states)?,
        actions: id_list(py, &plan.actions)?,
        reached: plan.reached,
        policy: want_policy.then(|| PyArray1::from_vec(py, sol.policy).unbind()),
    })
}

/// The result of `reach_chain` (see `apmdp.plan.solver.Solver.reach_chain`).
#[pyclass(frozen, name = "Chain", module = "apmdp._core")]
pub struct PyChain {
    /// World cells, the start first.
    #[pyo3(get)]
    cells: Py<PyList>,
    /// Actions of every step.
    #[pyo3(get)]
    actions: Py<PyList>,
    /// Per solved hop, the index in `cells` where it ended.
    #[pyo3(get)]
    ends: Py<PyList>,
    /// The hop with no plan, if any.
    #[pyo3(get)]
    failed: Option<usize>,
    /// The hop not solved because its start was in its `stop_at`, if any.
    #[pyo3(get)]
    stopped: Option<usize>,
    #[pyo3(get)]
    solves: u64,
    #[pyo3(get)]
    sweeps: u64,
    #[pyo3(get)]
    backups: u64,
    #[pyo3(get)]
    backups_paper: u64,
    /// Considered states, summed over the solves.
    #[pyo3(get)]
    n_considered: u64,
    #[pyo3(get)]
    converged: bool,
    /// The start's value in the last solve (NaN when none ran).
    #[pyo3(get)]
    last_value: f64,
}

/// One hop as Python passes it: `(mdp, goal, avoid, cells)`.
type PyHop<'py> = (
    Bound<'py, PyMdp>,
    PyReadonlyArray1<'py, bool>,
    PyReadonlyArray1<'py, bool>,
    PyReadonlyArray1<'py, i64>,
);

/// Solves a chain of hops in one call (`apmdp_core::solve_chain`): hop `i + 1` starts at
/// the world cell where hop `i` ended. `stop_at[i]` (optional) lists the world cells at
/// which hop `i` is not solved.
#[pyfunction]
#[pyo3(signature = (hops, start, objective, *, stop_at=None, max_plan_steps=None))]
pub fn reach_chain<'py>(
    py: Python<'py>,
    hops: Vec<PyHop<'py>>,
    start: i64,
    objective: &str,
    stop_at: Option<Vec<Option<PyReadonlyArray1<'py, i64>>>>,
    max_plan_steps: Option<usize>,
) -> PyResult<PyChain> {
    let (obj, opts) = planner_options(py, objective, max_plan_steps)?;
    if let Some(s) = &stop_at {
        if s.len() != hops.len() {
            return Err(argument_error(
                py,
                format!(
                    "stop_at has length {}, expected {} (one entry per hop)",
                    s.len(),
                    hops.len()
                ),
            ));
        }
    }
    let contiguous = |what: &str, i: usize| {
        argument_error(
            py,
            format!("hop {i}: {what} must be a contiguous 1-d array"),
        )
    };
    let mut core_hops: Vec<Hop<'_>> = Vec::with_capacity(hops.len());
    for (i, (mdp, goal, avoid, cells)) in hops.iter().enumerate() {
        let stop = match stop_at.as_ref().and_then(|s| s[i].as_ref()) {
            Some(a) => a.as_slice().map_err(|_| contiguous("stop_at", i))?,
            None => &[],
        };
        core_hops.push(Hop {
            mdp: &mdp.get().inner,
            goal: goal.as_slice().map_err(|_| contiguous("goal", i))?,
            avoid: avoid.as_slice().map_err(|_| contiguous("avoid", i))?,
            cells: cells.as_slice().map_err(|_| contiguous("cells", i))?,
            stop_at: stop,
        });
    }
    let c = detached(py, |stop| {
        apmdp_core::solve_chain(&core_hops, start, obj, &opts, stop)
    })?
    .map_err(|e| solve_error(py, e))?;
    let (failed, stopped) = match c.end {
        ChainEnd::Done => (None, None),
        ChainEnd::Failed(i) => (Some(i), None),
        ChainEnd::Stopped(i) => (None, Some(i)),
    };
    Ok(PyChain {
        cells: PyList::new(py, &c.cells)?.unbind(),
        actions: id_list(py, &c.actions)?,
        ends: id_list(py, &c.ends)?,
        failed,
        stopped,
        solves: c.solves,
        sweeps: c.sweeps,
        backups: c.backups,
        backups_paper: c.backups_paper,
        n_considered: c.considered,
        converged: c.converged,
        last_value: c.last_value,
    })
}
