"""Lexicographic ``steps`` (maximal probability first, then fewest expected steps) against
Storm and against exact evaluations of the returned policy.

Where the target is reached with probability 1, ``steps`` is unchanged. Elsewhere the core
now also returns a policy: on random MDPs its maximal probabilities agree with Storm's
``Pmax``, the policy attains them (its own chain solved exactly), and ``steps_to_end`` is
the policy's own expected number of steps until the run ends. On a small slippery world
where a slip can push the robot into a forbidden cell, P-MDP's policy attains Storm's
``Pmax`` of the task (evaluated by :mod:`apmdp.plan.evaluate`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import apmdp
from apmdp import worlds
from apmdp.env.world import World
from apmdp.ltl import parse
from apmdp.plan.evaluate import evaluate_policy
from apmdp.plan.pmdp import task_product
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Solver, SolverSettings

SLIP = 0.2


def _storm() -> tuple[Any, Any]:
    """stormpy and the Storm-oracle helpers; the calling test is skipped without stormpy
    (only the tests that ask Storm: the others run whatever is installed)."""
    storm = pytest.importorskip("stormpy", reason="stormpy (the oracle) is not installed")
    import test_storm_oracle_mdp as oracle

    return storm, oracle


def policy_chain(
    sp: np.ndarray, rp: np.ndarray, col: np.ndarray, prob: np.ndarray, policy: np.ndarray
) -> np.ndarray:
    """The Markov chain of a policy as a dense matrix (no action: absorbing)."""
    n = len(sp) - 1
    p = np.zeros((n, n))
    for s in range(n):
        if policy[s] < 0:
            p[s, s] = 1.0
            continue
        r = sp[s] + policy[s]
        for e in range(rp[r], rp[r + 1]):
            p[s, col[e]] += prob[e]
    return p


def chain_probability(p: np.ndarray, target: np.ndarray, positive: np.ndarray) -> np.ndarray:
    """Probability of reaching ``target`` in the chain ``p``: a linear solve over the states
    that reach it (``positive``, targets excluded), 1 on targets, 0 elsewhere."""
    inner = positive & ~target
    out = target.astype(float)
    a = np.eye(int(inner.sum())) - p[np.ix_(inner, inner)]
    out[inner] = np.linalg.solve(a, p[np.ix_(inner, target)].sum(axis=1))
    return out


def chain_steps(p: np.ndarray, end: np.ndarray, proper: np.ndarray) -> np.ndarray:
    """Expected steps until ``end`` in the chain ``p`` from the ``proper`` non-end states."""
    inner = proper & ~end
    out = np.where(end, 0.0, np.inf)
    a = np.eye(int(inner.sum())) - p[np.ix_(inner, inner)]
    out[inner] = np.linalg.solve(a, np.ones(int(inner.sum())))
    return out


@pytest.mark.parametrize("seed", range(30))
def test_random_mdps_agree_with_storm_and_the_policy_attains_pmax(seed: int) -> None:
    stormpy, oracle = _storm()
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 30))
    sp, rp, col, prob = oracle.random_csr(rng, n)
    target = rng.random(n) < 0.15
    target[rng.integers(n)] = True
    avoid = (rng.random(n) < 0.2) & ~target
    mdp = apmdp.MDP(sp, rp, col, prob)
    model = oracle.to_storm(sp, rp, col, prob, target, avoid)
    (prop,) = stormpy.parse_properties('Pmax=? [F "goal"]')
    env = oracle.precise_environment()
    storm_p = np.array(stormpy.model_checking(model, prop, environment=env).get_value_vector())

    res = apmdp.solve(mdp, objective="steps", target=target, avoid=avoid)
    assert res.probability is not None and res.steps_to_end is not None
    np.testing.assert_allclose(res.probability, storm_p, rtol=0, atol=1e-6)
    # Graph-decided values are exact.
    assert np.all(res.probability[storm_p == 0.0] == 0.0)
    assert np.all(res.probability[np.isfinite(res.values)] == 1.0)
    # `values` keep their meaning: finite exactly where the probability is 1.
    assert np.array_equal(np.isfinite(res.values), res.probability == 1.0)
    end = target | avoid | (res.probability == 0.0)
    assert np.all(res.policy[~end] >= 0) and np.all(res.policy[end] == -1)
    # The policy's own chain: it attains Pmax, and steps_to_end is its expected length.
    p = policy_chain(sp, rp, col, prob, res.policy)
    positive = storm_p > 0
    np.testing.assert_allclose(chain_probability(p, target, positive), storm_p, rtol=0, atol=1e-6)
    proper = np.isfinite(res.steps_to_end)
    assert np.all(proper[~end])  # the policy ends almost surely from every state
    steps = chain_steps(p, end, proper)
    # States of probability 0 end the run when entered, but have no action themselves.
    steps[end & ~target & ~avoid] = np.inf
    np.testing.assert_allclose(steps, res.steps_to_end, rtol=1e-7, atol=1e-9)
    # The planners' entry point: the start's probability, and a plan whenever it is > 0.
    solver = Solver(SolverSettings("steps"), PlanStats(method="pmdp", objective="steps"))
    for s0 in range(n):
        found = solver.reach(mdp, target, avoid, s0)
        assert solver.last_start_probability == pytest.approx(storm_p[s0], abs=1e-6)
        assert (found is not None) == (storm_p[s0] > 0), s0
        if found is not None:
            assert target[found.states[-1]]
            # (A solve from a start sweeps only what it reaches: the same values to 1e-9.)
            assert found.probability == pytest.approx(res.probability[s0], abs=1e-9)
            assert found.expected == pytest.approx(res.values[s0], rel=1e-9)


def gap_world(lava: list[list[int]]) -> World:
    """Two 3x3 rooms in a row; ``lava`` cells in between, the goal at the far end."""
    places = {"lava": {"cells": lava}, "goal": {"cells": [[2, 6, 1]]}}
    return worlds.grid(1, 2, 1, 3, places=places, start=(1, 1, 1))


def storm_pmax(world: World, text: str, slip: float, tmp_path) -> float:
    """Storm's maximal probability of ``text`` from the world's start (exact method)."""
    stormpy, oracle = _storm()
    path = tmp_path / "world.prism"
    path.write_text(world.to_prism(slip=slip))
    program = stormpy.parse_prism_program(str(path))
    (prop,) = stormpy.parse_properties(f"Pmax=? [ {parse(text).to_prism()} ]", program)
    model = stormpy.build_model(program, [prop])
    env = oracle.precise_environment()
    result = stormpy.model_checking(model, prop, environment=env)
    return float(result.get_value(model.initial_states[0]))


def test_slippery_gap_policy_attains_storm_pmax(tmp_path) -> None:
    # Lava on both sides of the middle cell of the corridor: every action there risks a
    # slip into it, so no policy completes the task with probability 1.
    world = gap_world([[1, 3, 1], [3, 3, 1]])
    text = "F goal & G !lava"
    want = storm_pmax(world, text, SLIP, tmp_path)
    assert 0.0 < want < 1.0
    for method in ("pmdp", "apmdp-level0"):
        res = apmdp.plan(world, text, method=method, slip=SLIP)
        assert res.solved and res.policy is not None and res.task is not None, method
        assert res.success_probability == pytest.approx(want, abs=1e-6), method
        assert res.expected_steps is None and "probability" in res.stats.note
        again = evaluate_policy(world, res.task, res.policy, world.start, slip=SLIP)
        assert again.success_probability == res.success_probability
    # The core's own value of the product's start is the same maximum.
    task = res.task
    product = task_product(world.to_mdp(SLIP), task, world.start_index)
    sol = apmdp.solve(
        product.mdp,
        objective="steps",
        target=product.accepting,
        avoid=product.rejecting,
        start=product.start,
    )
    assert sol.probability is not None
    assert sol.probability[product.start] == pytest.approx(want, abs=1e-6)
    assert sol.values[product.start] == np.inf
    assert sol.plan is not None and sol.plan.reached


def test_a_policy_that_waits_for_a_slip_has_a_plan(tmp_path) -> None:
    # One lava cell: completing with probability 1 needs waiting (bumping into a wall)
    # for a slip past it, so the most likely walk stays put; the plan is the shortest
    # execution instead, its slip reported as the move that happened (it replays).
    world = gap_world([[2, 2, 1]])
    text = "F goal & G !lava"
    assert storm_pmax(world, text, SLIP, tmp_path) == pytest.approx(1.0, abs=1e-9)
    res = apmdp.plan(world, text, method="pmdp", slip=SLIP)
    assert res.solved and res.success_probability == 1.0 and res.check is not None
    assert res.check.ok and res.cells[-1] == (2, 6, 1)


def test_unreachable_with_slip_is_infeasible() -> None:
    world = gap_world([[1, 3, 1], [2, 3, 1], [3, 3, 1]])
    for method in ("pmdp", "apmdp-level0"):
        res = apmdp.plan(world, "F goal & G !lava", method=method, slip=SLIP)
        assert res.status == "infeasible", method
        assert res.stats.note == "no policy can complete the task from the start, however it slips"


def test_deterministic_worlds_are_unchanged() -> None:
    e1 = worlds.get("e1")
    mdp = e1.to_mdp(0.0)
    target = np.zeros(mdp.n_states, dtype=bool)
    target[e1.n_cells - 1] = True
    res = apmdp.solve(mdp, objective="steps", target=target, start=0)
    assert res.probability is not None and res.steps_to_end is not None
    considered = ~np.isnan(res.values)
    assert np.array_equal(res.probability[considered] == 1.0, np.isfinite(res.values[considered]))
    solver = Solver(SolverSettings("steps"), PlanStats(method="pmdp", objective="steps"))
    found = solver.reach(mdp, target, np.zeros_like(target), 0)
    assert found is not None and found.probability == 1.0
    assert found.expected == len(found.actions) == res.values[0]
    # The paper's objective computes no probability: its plans count as certain.
    paper = Solver(SolverSettings("paper"), PlanStats(method="pmdp", objective="paper"))
    got = paper.reach(mdp, target, np.zeros_like(target), 0)
    assert got is not None and got.probability == 1.0
    assert np.isnan(paper.last_start_probability)
    plain = apmdp.solve(mdp, objective="reach", target=target)
    assert plain.probability is None and plain.steps_to_end is None
