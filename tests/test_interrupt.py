"""Ctrl-C ends every long call into the core, at any moment, with no timing in the tests.

The core polls its stop flag once per 65,536 units of work (states, rows, entries); the
binding's one helper (``rust/apmdp-py/src/interrupt.rs``) then runs the signal handlers.
A test hook, ``apmdp._core._set_poll_hook(hook)``, calls ``hook(n)`` at every poll ``n``
of a call. Here the hook raises a real SIGINT at an exact poll (``signal.raise_signal``,
or ``os.kill`` on this process), so the signal is delivered at a known point of the call,
and the test asserts ``KeyboardInterrupt``, that the core stopped at that very poll, and
that the process (and the same model) is usable afterwards. Polls are counted once per
model first, so the chosen polls are spread over the whole call: first, middle, last.
"""

from __future__ import annotations

import itertools
import os
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

import apmdp
from apmdp import _core

#: Large enough that every phase of a call polls at least once (the core polls every 2**16).
N = 200_000


@pytest.fixture(autouse=True)
def _default_sigint() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt (Python's default), whatever the runner installed."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        _core._set_poll_hook(None)


@contextmanager
def poll_hook(hook: Callable[[int], object]) -> Iterator[None]:
    _core._set_poll_hook(hook)
    try:
        yield
    finally:
        _core._set_poll_hook(None)


def count_polls(call: Callable[[], Any]) -> int:
    """How often ``call`` polls, over all its calls into the core (after one warm-up call:
    models build some tables once). The hook's argument numbers the polls of one call."""
    call()
    seen: list[int] = []
    with poll_hook(seen.append):
        call()
    assert seen and seen[0] == 1
    assert all(b in (a + 1, 1) for a, b in itertools.pairwise(seen))
    return len(seen)


def sigint_at(k: int, seen: list[int], *, kill: bool = False) -> Callable[[int], None]:
    """A hook that records the polls and delivers a real SIGINT at the ``k``-th one."""

    def hook(n: int) -> None:
        seen.append(n)
        if len(seen) == k:
            if kill:
                os.kill(os.getpid(), signal.SIGINT)
            else:
                signal.raise_signal(signal.SIGINT)

    return hook


def spread(total: int) -> list[int]:
    """Polls spread over a call: the first, quarters, the last."""
    return sorted({1, 2, max(1, total // 4), max(1, total // 2), max(1, 3 * total // 4), total})


def assert_interruptible(call: Callable[[], Any], *, min_polls: int = 3) -> int:
    """SIGINT at polls spread over ``call`` raises KeyboardInterrupt right at that poll."""
    total = count_polls(call)
    assert total >= min_polls, f"only {total} polls"
    for k in spread(total):
        seen: list[int] = []
        with poll_hook(sigint_at(k, seen)), pytest.raises(KeyboardInterrupt):
            call()
        assert len(seen) == k, f"went on after poll {k} of {total}"
    return total


def slippery_ring(n: int, slip: float = 0.5) -> apmdp.MDP:
    """Action 0: forward w.p. 1 - slip, else stay; action 1: back."""
    s = np.arange(n)
    sp = np.arange(0, 2 * n + 1, 2)
    rp = np.stack([np.arange(0, 3 * n, 3), np.arange(2, 3 * n, 3)], axis=1).reshape(-1)
    rp = np.append(rp, 3 * n)
    col = np.stack([(s + 1) % n, s, (s - 1) % n], axis=1).reshape(-1)
    prob = np.tile([1 - slip, slip, 1.0], n)
    return apmdp.MDP(sp, rp, col, prob)


@pytest.fixture(scope="module")
def ring() -> apmdp.MDP:
    return slippery_ring(N)


@pytest.fixture(scope="module")
def target() -> np.ndarray:
    t = np.zeros(N, dtype=bool)
    t[0] = True
    return t


@pytest.mark.parametrize(
    ("objective", "method"),
    [
        ("steps", "gauss-seidel"),
        ("reach", "gauss-seidel"),
        ("paper", "gauss-seidel"),
        ("steps", "jacobi"),
    ],
)
def test_sigint_at_any_poll_of_a_solve(ring, target, objective, method):
    kw = {"objective": objective, "target": target, "start": N // 2, "method": method}
    if objective != "paper":
        kw["max_sweeps"] = 4
    if method == "jacobi":
        kw["parallel_threshold"] = 0
    reference = apmdp.solve(ring, **kw)
    assert_interruptible(lambda: apmdp.solve(ring, **kw))
    # Usable afterwards: the same model solves to the same result.
    again = apmdp.solve(ring, **kw)
    np.testing.assert_array_equal(again.values, reference.values)
    assert again.plan == reference.plan


def test_sigint_by_kill_during_the_planners_solve():
    # The planners' own entry point (_core.reach through plan.solver.Solver), on a
    # deterministic grid (solved exactly in one sweep), the signal sent with os.kill.
    from apmdp.plan.result import PlanStats
    from apmdp.plan.solver import Solver, SolverSettings

    table = grid_world(500, 400)
    mdp = apmdp.MDP.from_successors(table)
    n = table.shape[0]
    target = np.zeros(n, dtype=bool)
    target[n - 1] = True
    avoid = np.zeros(n, dtype=bool)
    solver = Solver(SolverSettings("steps"), PlanStats(method="pmdp", objective="steps"))

    def call():
        return solver.reach(mdp, target, avoid, 0, policy=True)

    total = count_polls(call)
    assert total >= 3
    for k in spread(total):
        seen: list[int] = []
        with poll_hook(sigint_at(k, seen, kill=True)), pytest.raises(KeyboardInterrupt):
            call()
        assert len(seen) == k
    found = call()
    assert found is not None and len(found.actions) == 499 + 399


def test_sigint_at_any_poll_of_a_chain_and_the_reachability_calls():
    # reach_chain (two hops on one large model), completable, forward and backward
    # reachability: each one call through the binding's one helper.
    from apmdp.plan.result import PlanStats
    from apmdp.plan.solver import Hop, Solver, SolverSettings

    table = grid_world(400, 400)
    mdp = apmdp.MDP.from_successors(table)
    n = table.shape[0]
    cells = np.arange(n, dtype=np.int64)
    corner = np.zeros(n, dtype=bool)
    corner[n - 1] = True
    home = np.zeros(n, dtype=bool)
    home[0] = True
    none = np.zeros(n, dtype=bool)
    hops = [Hop(mdp, corner, none, cells), Hop(mdp, home, none, cells)]
    solver = Solver(SolverSettings("steps"), PlanStats(method="apmdp", objective="steps"))
    everything = np.ones(n, dtype=bool)
    calls = [
        lambda: solver.reach_chain(hops, 0),
        lambda: mdp.completable([(corner, everything), (home, everything)]),
        lambda: mdp.forward_reachable(0),
        lambda: mdp.backward_reachable(corner, everything),
    ]
    # The conversions of a large model's arrays back to numpy also release the GIL and poll.
    costly = apmdp.MDP.from_successors(table, cost=np.ones(table.size))
    calls += [mdp.to_csr, mdp.successors, lambda: costly.cost, slippery_ring(N).to_csr]
    for call in calls:
        assert_interruptible(call)
    c = solver.reach_chain(hops, 0)
    assert c.failed is None and len(c.actions) == 2 * (399 + 399)


def grid_world(width: int, height: int) -> np.ndarray:
    """A 4-connected grid successor table (moves into the border stay)."""
    idx = np.arange(width * height).reshape(height, width)
    ys, xs = np.divmod(np.arange(width * height), width)
    return np.stack(
        [
            idx[np.minimum(ys + 1, height - 1), xs],
            idx[np.maximum(ys - 1, 0), xs],
            idx[ys, np.maximum(xs - 1, 0)],
            idx[ys, np.minimum(xs + 1, width - 1)],
        ],
        axis=1,
    )


def test_sigint_at_any_poll_of_a_product_build():
    table = grid_world(500, 300)
    world = apmdp.MDP.from_successors(table)
    n = table.shape[0]
    # "F b" with b at the far corner: q0 --b--> q1 (accepting); 2 letters.
    letters = np.zeros(n, dtype=np.int64)
    letters[n - 1] = 1
    delta = np.array([[0, 1], [1, 1]])

    def call():
        return apmdp.build_product(world, letters, delta, q0=0, accepting=[False, True], start=0)

    expected = call().n_states
    assert_interruptible(call)
    assert call().n_states == expected


def test_sigint_while_a_large_mdp_is_checked():
    table = grid_world(500, 300)

    def call():
        return apmdp.MDP.from_successors(table)

    assert_interruptible(call, min_polls=2)
    assert call().n_states == table.shape[0]


def test_sigint_during_a_pmdp_plan_ends_it_and_planning_goes_on():
    # apmdp.plan end to end: product build, solve and extraction all poll.
    world = apmdp.worlds.grid(2, 2, 1, 120)
    task = "F room_4"

    def call():
        return apmdp.plan(world, task, method="pmdp")

    first = call()
    assert first.status == "solved"
    total = assert_interruptible(call)
    assert total >= 5
    again = call()
    assert again.status == "solved" and again.actions == first.actions


def test_an_exception_from_the_hook_is_raised_as_is(ring, target):
    class StopError(Exception):
        pass

    def hook(n: int) -> None:
        raise StopError(n)

    with poll_hook(hook), pytest.raises(StopError) as info:
        apmdp.solve(ring, target=target, max_sweeps=2)
    assert info.value.args == (1,)
