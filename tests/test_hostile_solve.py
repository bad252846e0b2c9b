"""Hostile and careless arguments to solve(), extract_plan(), MDP, build_product() and the
planners' solver: each raises the project's typed error naming the value, or (for caps that
only mean "as many as you like") is accepted as that; no input aborts the process."""

from __future__ import annotations

import numpy as np
import pytest

import apmdp
from apmdp.errors import InvalidArgumentError, InvalidModelError
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver, SolverSettings

HUGE = 2**70
GIANT = 10**400  # too large for a float


@pytest.fixture
def two() -> apmdp.MDP:
    return apmdp.MDP.from_successors([[1], [0]])


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"max_sweeps": True}, "max_sweeps is True"),
        ({"max_sweeps": 3.0}, "max_sweeps is 3.0"),
        ({"max_sweeps": -1}, "max_sweeps is -1"),
        ({"max_sweeps": "10"}, "max_sweeps is '10'"),
        ({"max_plan_steps": -5}, "max_plan_steps is -5"),
        ({"max_plan_steps": 1.5}, "max_plan_steps is 1.5"),
        ({"n_threads": 10_000}, "n_threads is 10000, expected at most 1024"),
        ({"n_threads": HUGE}, "n_threads is 1180591620717411303424"),
        ({"n_threads": True}, "n_threads is True"),
        ({"n_threads": 2.0}, "n_threads is 2.0"),
        ({"n_threads": -3}, "n_threads is -3"),
        ({"tol": float("nan")}, "tol is nan"),
        ({"tol": float("inf")}, "tol is inf"),
        ({"tol": "1e-4"}, "tol is '1e-4'"),
        ({"tol": True}, "tol is True"),
        ({"tol": GIANT}, "too large for a float"),
        ({"gamma": float("nan")}, "gamma is nan"),
        ({"gamma": True}, "gamma is True"),
        ({"gamma": "0.9"}, "gamma is '0.9'"),
        ({"v0": "1.5"}, "v0 is '1.5'"),
        ({"v0": True}, "v0 is True"),
        ({"v0": GIANT}, "too large for a float"),
        ({"v0": float("inf")}, "v0 is inf"),
        ({"time_limit": "1"}, "time_limit is '1'"),
        ({"time_limit": True}, "time_limit is True"),
        ({"time_limit": float("nan")}, "time_limit is nan"),
        ({"time_limit": -0.5}, "time_limit is -0.5"),
        ({"parallel_threshold": True}, "parallel_threshold is True"),
        ({"parallel_threshold": -1}, "parallel_threshold is -1"),
        ({"reorder_threshold": True}, "reorder_threshold is True"),
        ({"reorder_threshold": 0.5}, "reorder_threshold is 0.5"),
        ({"method": 1}, "method is 1"),
        ({"method": "SOR"}, "method is 'SOR'"),
        ({"order": 5}, "order must be 1-dimensional"),
        ({"order": None}, "order must hold integers"),
        ({"order": "random"}, "order is 'random'"),
        ({"objective": None}, "objective is None"),
        ({"objective": 5}, "objective is 5"),
        ({"start": True}, "start is True"),
        ({"start": 1.0}, "start is 1.0"),
        ({"start": HUGE}, "start is 1180591620717411303424, out of range"),
        ({"start": -1}, "start is -1, out of range"),
    ],
)
def test_bad_solve_keywords_raise_typed_errors(two, kwargs, fragment):
    with pytest.raises(InvalidArgumentError) as info:
        apmdp.solve(two, target=[True, False], **kwargs)
    assert isinstance(info.value, ValueError)
    assert fragment in str(info.value)


def test_solve_refuses_what_is_not_an_mdp():
    for bad in ("mdp", None, 3, apmdp.MDP.from_successors([[0]])._core):
        with pytest.raises(InvalidArgumentError, match=r"mdp is .*expected an apmdp\.MDP"):
            apmdp.solve(bad, target=[True])  # type: ignore[arg-type]


def test_huge_caps_mean_no_cap(two):
    res = apmdp.solve(two, target=[True, False], max_sweeps=HUGE, parallel_threshold=HUGE)
    assert res.converged
    res = apmdp.solve(two, target=[True, False], reorder_threshold=HUGE, time_limit=1e300)
    assert res.converged
    res = apmdp.solve(two, target=[True, False], time_limit=float("inf"), start=np.int64(1))
    assert res.plan is not None and res.plan.reached


@pytest.mark.parametrize("cap", [2**63, 2**64, HUGE])
def test_max_plan_steps_of_any_size_does_not_abort(cap):
    # No target: the discounted policy walks the ring forever; the plan stops after
    # n_states steps (a longer walk repeats its cycle), whatever the cap.
    ring = apmdp.MDP.from_successors([[(s + 1) % 7] for s in range(7)])
    res = apmdp.solve(ring, objective="discounted", start=0, max_plan_steps=cap)
    assert res.plan is not None and len(res.plan) == 7 and not res.plan.reached
    plan = apmdp.extract_plan(ring, res.policy, 0, stop=[False] * 7, max_steps=cap)
    assert len(plan) == 7


def test_many_threads_are_capped_not_started():
    # 1024 threads asked for 2 states: no pool at all (one block of states), same result.
    mdp = apmdp.MDP.from_successors([[1], [0]])
    kw = {"target": [True, False], "method": "jacobi", "parallel_threshold": 0}
    res = apmdp.solve(mdp, n_threads=1024, **kw)
    assert res.values.tolist() == apmdp.solve(mdp, n_threads=1, **kw).values.tolist()
    assert apmdp.solve(mdp, n_threads=np.int64(2), **kw).converged


def test_extract_plan_arguments(two):
    with pytest.raises(InvalidArgumentError, match="mdp is 'two'"):
        apmdp.extract_plan("two", [0, 0], 0, stop=[False, True])  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="policy holds 1099511627776"):
        apmdp.extract_plan(two, [2**40, 0], 0, stop=[False, True])
    with pytest.raises(InvalidArgumentError, match="start is True"):
        apmdp.extract_plan(two, [0, 0], True, stop=[False, True])
    with pytest.raises(InvalidArgumentError, match=r"max_steps is 2\.0"):
        apmdp.extract_plan(two, [0, 0], 0, stop=[False, True], max_steps=2.0)  # type: ignore[arg-type]
    assert apmdp.extract_plan(two, [0, 0], 0, stop=[False, True], max_steps=HUGE).reached


def test_mdp_constructors_refuse_bad_numbers():
    with pytest.raises(InvalidModelError, match="cost"):
        apmdp.MDP.from_successors([[1], [0]], cost="abc")
    with pytest.raises(InvalidModelError, match="cost"):
        apmdp.MDP.from_successors([[1], [0]], cost=[GIANT, 1.0])
    with pytest.raises(InvalidModelError, match="cost"):
        apmdp.MDP([0, 1], [0, 1], [0], [1.0], cost=[GIANT])
    with pytest.raises(InvalidModelError, match="prob"):
        apmdp.MDP([0, 1], [0, 1], [0], [GIANT])
    with pytest.raises(InvalidModelError, match="col"):
        apmdp.MDP([0, 1], [0, 1], [HUGE], [1.0])
    with pytest.raises(InvalidModelError, match="cost"):
        apmdp.MDP.from_dense([[[1.0]]], cost=[[object()]])
    with pytest.raises(InvalidModelError, match="cost"):
        apmdp.MDP.from_successors([[1], [0]], cost=[float("nan"), 1.0])


def test_product_builder_arguments():
    world = apmdp.MDP.from_successors([[1], [0]])
    kw = {"q0": 0, "accepting": [False, True], "start": 0}
    letters, delta = [0, 1], [[0, 1], [1, 1]]
    assert apmdp.build_product(world, letters, delta, max_states=HUGE, **kw).n_states == 2
    for bad, fragment in [
        ({"max_states": True}, "max_states is True"),
        ({"max_states": 0}, "max_states is 0"),
        ({"max_states": 10.0}, "max_states is 10.0"),
        ({"q0": True}, "q0 is True"),
        ({"q0": HUGE}, "q0 is 1180591620717411303424, out of range"),
        ({"start": 1.0}, "start is 1.0"),
    ]:
        with pytest.raises(InvalidArgumentError) as info:
            apmdp.build_product(world, letters, delta, **{**kw, **bad})
        assert fragment in str(info.value)
    with pytest.raises(InvalidArgumentError, match="world is 'w'"):
        apmdp.build_product("w", letters, delta, **kw)  # type: ignore[arg-type]
    product = apmdp.build_product(world, letters, delta, **kw)
    assert product.state.dtype == np.uint32 and product.state.tolist() == [0, 1]


def test_planner_solver_settings_are_checked():
    with pytest.raises(InvalidArgumentError, match="objective is 'fast'"):
        SolverSettings("fast")
    for bad in (True, 0, 1.5):
        with pytest.raises(InvalidArgumentError, match="max_plan_steps"):
            SolverSettings("steps", max_plan_steps=bad)  # type: ignore[arg-type]
    # A cap larger than the core's integers is the number of states.
    solver = Solver(SolverSettings("paper", max_plan_steps=HUGE), PlanStats("pmdp", "paper"))
    mdp = apmdp.MDP.from_successors([[1], [2], [2]])
    found = solver.reach(mdp, np.array([False, False, True]), np.zeros(3, bool), 0)
    assert found is not None and found.states == [0, 1, 2]


def test_messages_quote_at_most_80_characters(two):
    with pytest.raises(InvalidArgumentError) as info:
        apmdp.solve(two, target=[True, False], max_sweeps="x" * 10_000)
    assert len(str(info.value)) < 200
