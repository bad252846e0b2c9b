"""apmdp.solve against the pure-numpy reference solver (hypothesis on random small MDPs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import apmdp
from apmdp.errors import InvalidArgumentError, InvalidModelError
from reference_solver import (
    DenseMDP,
    chain_expected_cost,
    chain_reach_prob,
    max_reach_prob,
    min_expected_cost,
    reachable,
    simple_rl_vi,
)

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def random_mdps(draw, max_states: int = 7, max_actions: int = 3, costs: bool = False):
    n = draw(st.integers(1, max_states))
    rows_of, dists, cost = [], [], []
    for _s in range(n):
        k = draw(st.integers(1, max_actions))
        rs = []
        for _a in range(k):
            succ = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=3, unique=True))
            w = np.array(draw(st.lists(st.integers(1, 4), min_size=len(succ), max_size=len(succ))))
            p = np.zeros(n)
            p[succ] = w / w.sum()
            rs.append(len(dists))
            dists.append(p)
            cost.append(draw(st.sampled_from([0.5, 1.0, 2.0, 3.0])) if costs else 1.0)
        rows_of.append(rs)
    m = DenseMDP(np.array(dists), rows_of, np.array(cost))
    target = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    if not target.any():
        target[draw(st.integers(0, n - 1))] = True
    avoid = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n))) & ~target
    return m, target, avoid


def to_apmdp(m: DenseMDP, with_cost: bool = False) -> apmdp.MDP:
    sp, rp, col, prob = m.to_csr()
    return apmdp.MDP(sp, rp, col, prob, cost=m.cost if with_cost else None)


def rows_of_policy(m: DenseMDP, policy: np.ndarray) -> np.ndarray:
    return np.array([m.rows_of[s][a] if a >= 0 else -1 for s, a in enumerate(policy)])


@SETTINGS
@given(random_mdps(costs=True), st.sampled_from(["gauss-seidel", "jacobi"]))
def test_steps_match_policy_iteration(case, method):
    m, target, avoid = case
    mdp = to_apmdp(m, with_cost=True)
    ref, _ = min_expected_cost(m, target, avoid)
    res = apmdp.solve(
        mdp, objective="steps", target=target, avoid=avoid, method=method, parallel_threshold=0
    )
    assert res.converged
    assert np.array_equal(np.isinf(res.values), np.isinf(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(res.values[fin], ref[fin], rtol=1e-7, atol=1e-7)
    # the greedy policy is optimal: its own expected cost equals the optimum
    solvable = fin & ~target
    pol = rows_of_policy(m, np.where(solvable, res.policy, -1))
    assert (pol[solvable] >= 0).all()
    cost = chain_expected_cost(m, np.where(solvable, pol, -1), ~solvable)
    np.testing.assert_allclose(cost[solvable], ref[solvable], rtol=1e-6, atol=1e-6)


@SETTINGS
@given(random_mdps(), st.sampled_from(["gauss-seidel", "jacobi"]))
def test_reach_matches_reference_and_policy_attains_it(case, method):
    m, target, avoid = case
    mdp = to_apmdp(m)
    ref = max_reach_prob(m, target, avoid)
    res = apmdp.solve(mdp, objective="reach", target=target, avoid=avoid, method=method)
    np.testing.assert_allclose(res.values, ref, atol=1e-8)
    pol = rows_of_policy(m, res.policy)
    attained = chain_reach_prob(m, pol, target, avoid)
    np.testing.assert_allclose(attained, ref, atol=1e-7)


@SETTINGS
@given(random_mdps(), st.data())
def test_start_restricts_to_reachable_states(case, data):
    m, target, avoid = case
    start = data.draw(st.integers(0, m.n - 1))
    mdp = to_apmdp(m)
    res = apmdp.solve(mdp, objective="steps", target=target, avoid=avoid, start=start)
    scope = reachable(m, start, target | avoid)
    assert res.n_considered == scope.sum()
    assert np.isnan(res.values[~scope]).all()
    assert (res.policy[~scope] == -1).all()
    full = apmdp.solve(mdp, objective="steps", target=target, avoid=avoid)
    np.testing.assert_allclose(res.values[scope], full.values[scope], rtol=1e-9, atol=1e-9)
    assert res.plan is not None and res.plan.states[0] == start


@SETTINGS
@given(random_mdps(), st.data(), st.sampled_from([1e-4, 1e-8]), st.integers(1, 60))
def test_discounted_is_the_reference_loop(case, data, tol, cap):
    m, target, avoid = case
    start = data.draw(st.integers(0, m.n - 1))
    terminal = target | avoid
    scope = reachable(m, start, terminal)
    order = [int(s) for s in data.draw(st.permutations(np.flatnonzero(scope).tolist()))]
    arrival = np.where(target, 100.0, np.where(avoid, -100.0, -1.0))
    ref_v, ref_it, ref_backups = simple_rl_vi(m, order, terminal, arrival, 0.99, tol, cap)
    res = apmdp.solve(
        to_apmdp(m),
        objective="paper",
        target=target,
        avoid=avoid,
        start=start,
        tol=tol,
        max_sweeps=cap,
        order=np.array(order),
    )
    assert res.sweeps == ref_it
    assert res.backups_paper == ref_backups == ref_it * scope.sum()
    assert res.backups == ref_it * (scope & ~terminal).sum()
    np.testing.assert_allclose(res.values[scope], ref_v[scope], rtol=1e-12, atol=1e-9)
    assert res.status == ("converged" if res.residual <= tol else "sweep_cap")


@SETTINGS
@given(random_mdps(), st.sampled_from(["gauss-seidel", "jacobi"]), st.floats(0.5, 0.99))
def test_discounted_bellman_residual_below_tolerance(case, method, gamma):
    m, target, avoid = case
    rng = np.random.default_rng(0)
    reward = rng.normal(size=len(m.cost))
    arrival = rng.normal(size=m.n)
    res = apmdp.solve(
        to_apmdp(m),
        objective="discounted",
        target=target,
        avoid=avoid,
        gamma=gamma,
        reward=reward,
        arrival_reward=arrival,
        tol=1e-9,
        method=method,
    )
    v = res.values
    term = target | avoid
    for s in np.flatnonzero(~term):
        best = max(reward[r] + m.P[r] @ (arrival + gamma * v) for r in m.rows_of[s])
        assert abs(best - v[s]) <= 1e-9 + 1e-12
        chosen = m.rows_of[s][res.policy[s]]
        assert reward[chosen] + m.P[chosen] @ (arrival + gamma * v) >= best - 1e-9


def grid(width: int, height: int) -> np.ndarray:
    """A 4-connected grid (north, south, west, east; moves into the border stay)."""
    idx = np.arange(width * height).reshape(height, width)
    ys, xs = np.divmod(np.arange(width * height), width)
    north = idx[np.minimum(ys + 1, height - 1), xs]
    south = idx[np.maximum(ys - 1, 0), xs]
    west = idx[ys, np.maximum(xs - 1, 0)]
    east = idx[ys, np.minimum(xs + 1, width - 1)]
    return np.stack([north, south, west, east], axis=1)


def bfs_distance(table: np.ndarray, target: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    n = table.shape[0]
    dist = np.full(n, np.inf)
    dist[target] = 0
    frontier = list(np.flatnonzero(target))
    d = 0
    while frontier:
        d += 1
        nxt = []
        for s in range(n):
            if np.isinf(dist[s]) and not blocked[s] and any(dist[t] == d - 1 for t in table[s]):
                dist[s] = d
                nxt.append(s)
        frontier = nxt
    return dist


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_deterministic_grid_is_exact_and_plan_is_shortest(method):
    table = grid(9, 7)
    n = table.shape[0]
    target = np.zeros(n, bool)
    target[n - 1] = True
    avoid = np.zeros(n, bool)
    avoid[[10, 19, 28, 37]] = True  # a wall of failure cells
    mdp = apmdp.MDP.from_successors(table)
    res = apmdp.solve(mdp, target=target, avoid=avoid, start=0, method=method)
    ref = bfs_distance(table, target, avoid)
    scope = ~np.isnan(res.values)
    assert np.array_equal(res.values[scope & ~avoid], ref[scope & ~avoid])
    plan = res.plan
    assert plan is not None and plan.reached and len(plan) == ref[0]
    s = 0
    for state, action in plan.steps:
        assert state == s
        s = table[s, action]
    assert s == plan.final_state == n - 1
    # build once, solve many: a second target on the same MDP
    t2 = np.zeros(n, bool)
    t2[8] = True
    res2 = apmdp.solve(mdp, target=t2, start=0, method=method)
    assert res2.values[0] == 8 and len(res2.plan) == 8


def test_policy_tie_break_is_lowest_action():
    # four actions from 0, actions 1 and 3 both reach the target in one step
    mdp = apmdp.MDP.from_successors([[0, 1, 0, 1], [1, 1, 1, 1]])
    res = apmdp.solve(mdp, target=[False, True])
    assert res.policy[0] == 1
    paper = apmdp.solve(mdp, objective="paper", target=[False, True], start=0)
    assert paper.policy[0] == 1 and paper.values[0] == 100.0


def test_unreachable_target_is_infinite_and_plan_empty():
    mdp = apmdp.MDP.from_successors([[0], [1]])
    res = apmdp.solve(mdp, target=[False, True], start=0)
    assert res.values[0] == np.inf and res.policy[0] == -1
    assert res.plan is not None and not res.plan.reached and len(res.plan) == 0
    reach = apmdp.solve(mdp, objective="reach", target=[False, True])
    assert reach.values.tolist() == [0.0, 1.0]


def test_sweep_cap_and_time_limit_are_statuses():
    n = 2000
    # a slippery ring: forward w.p. 0.01, else back; the values creep up slowly from 0 (a
    # slip that stayed would be folded into the row and solved in a sweep)
    sp = np.arange(0, n + 1)
    rp = np.arange(0, 2 * n + 1, 2)
    col = np.stack([(np.arange(n) + 1) % n, (np.arange(n) - 1) % n], axis=1).reshape(-1)
    prob = np.tile([0.01, 0.99], n)
    mdp = apmdp.MDP(sp, rp, col, prob)
    target = np.zeros(n, bool)
    target[0] = True
    capped = apmdp.solve(mdp, target=target, max_sweeps=3, v0=0.0, tol=0.0)
    assert capped.status == "sweep_cap" and capped.sweeps == 3 and not capped.converged
    # A limit of 0 has passed before the first sweep: no timing involved.
    for method in ("gauss-seidel", "jacobi"):
        timed = apmdp.solve(mdp, target=target, tol=0.0, v0=0.0, time_limit=0.0, method=method)
        assert timed.status == "interrupted" and timed.sweeps == 0 and timed.backups == 0
    # An infinite limit is no limit.
    free = apmdp.solve(mdp, target=target, max_sweeps=2, time_limit=float("inf"))
    assert free.status == "sweep_cap"


# Ctrl-C: tests/test_interrupt.py (driven at exact polls of the core, no timing).


def test_extract_plan_follows_most_likely_successor():
    m = apmdp.MDP([0, 1, 2, 3], [0, 2, 3, 4], [1, 2, 2, 2], [0.3, 0.7, 1.0, 1.0])
    plan = apmdp.extract_plan(m, [0, 0, -1], 0, stop=[False, False, True])
    assert plan.states == (0, 2) and plan.reached
    ring = apmdp.MDP.from_successors([[(s + 1) % 10] for s in range(10)])
    capped = apmdp.extract_plan(ring, [0] * 10, 0, stop=[False] * 10, max_steps=5)
    assert capped.states == (0, 1, 2, 3, 4, 5) and not capped.reached
    # A walk longer than the number of states only repeats its cycle: it stops there.
    loop = apmdp.extract_plan(ring, [0] * 10, 3, stop=[False] * 10, max_steps=2**63)
    assert len(loop) == 10 and loop.states[-1] == 3 and not loop.reached


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"target": [True, False, True]}, "target has shape (3,)"),
        ({"target": [2, 0]}, "the value 2"),
        ({"target": [True, False], "avoid": ["x", "y"]}, "avoid"),
        ({"target": [True, False], "start": 5}, "start is 5"),
        ({"target": [True, False], "objective": "fast"}, "'fast'"),
        ({"target": [True, False], "method": "sor"}, "sor"),
        ({"target": [True, False], "order": "random"}, "random"),
        ({"target": [True, False], "order": [0, 0]}, "state 0 twice"),
        ({"target": [True, False], "order": [7]}, "order[0] is 7"),
        ({"target": [True, False], "tol": -1.0}, "tol is -1"),
        ({"target": [True, False], "v0": [0.0, np.nan]}, "v0[1] is NaN"),
        ({"target": [False, False]}, "needs a target"),
        ({"objective": "discounted", "gamma": 1.5}, "gamma is 1.5"),
        ({"objective": "discounted", "arrival_reward": [1.0, np.inf]}, "arrival_reward[1] is inf"),
        ({"objective": "discounted", "reward": [1.0]}, "reward has length 1"),
        (
            {"objective": "paper", "target": [True, False], "reward": [0.0, 0.0]},
            "fixes the rewards",
        ),
        ({"target": [True, False], "n_threads": 0}, "n_threads is 0"),
        ({"target": [True, False], "time_limit": -1.0}, "time_limit is -1"),
    ],
)
def test_bad_solve_arguments_name_the_value(kwargs, fragment):
    mdp = apmdp.MDP.from_successors([[1], [0]])
    with pytest.raises(InvalidArgumentError) as info:
        apmdp.solve(mdp, **kwargs)
    assert fragment in str(info.value)


def test_non_positive_cost_rejected_for_steps():
    mdp = apmdp.MDP.from_successors([[1, 0], [1, 1]], cost=[1.0, 0.0, 1.0, 1.0])
    with pytest.raises(InvalidModelError, match=r"cost\[1\] is 0"):
        apmdp.solve(mdp, target=[False, True])
    # the discounted objective does not use the cost
    assert apmdp.solve(mdp, objective="discounted", target=[False, True]).converged


@SETTINGS
@given(random_mdps(), st.sampled_from(["steps", "reach", "paper"]), st.data())
def test_renumbered_copy_is_identical(case, objective, data):
    m, target, avoid = case
    start = data.draw(st.integers(0, m.n - 1))
    mdp = to_apmdp(m)
    kw = {"objective": objective, "target": target, "avoid": avoid, "start": start}
    plain = apmdp.solve(mdp, **kw)
    copy = apmdp.solve(mdp, reorder_threshold=0, **kw)
    assert plain.sweeps == copy.sweeps
    np.testing.assert_array_equal(plain.values, copy.values)
    np.testing.assert_array_equal(plain.policy, copy.policy)
    assert plain.plan == copy.plan
