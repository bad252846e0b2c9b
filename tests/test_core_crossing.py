"""The core's planner-facing calls: one chain of hops per call, the paper's rewards in the
core, both reachability analyses, and the options and objective names defined once.

- ``Solver.reach_chain`` gives what the same sequence of ``Solver.reach`` calls gives
  (cells, actions, counts), on the rooms of E1 and E2.
- ``objective="paper"`` (rewards computed in the core) is bit-identical to the discounted
  objective with the paper's arrival rewards built in numpy.
- ``MDP.forward_reachable``, ``MDP.backward_reachable`` and ``MDP.completable`` agree with
  numpy breadth-first references; ``env.dynamics.reachable`` uses the core.
- Bad input raises typed errors naming the value.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from numpy.typing import NDArray

from apmdp import _core, worlds
from apmdp.env import dynamics
from apmdp.errors import InvalidArgumentError
from apmdp.mdp import MDP
from apmdp.plan.options import Objective as PlanObjective
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import OBJECTIVES, Hop, Solver, SolverSettings
from apmdp.solve import (
    DEFAULT_MAX_SWEEPS,
    DEFAULT_TOL,
    PAPER_FAIL_REWARD,
    PAPER_GAMMA,
    PAPER_GOAL_REWARD,
    PAPER_MAX_SWEEPS,
    PAPER_STAY_REWARD,
    PAPER_TOL,
    Objective,
    SolveResult,
    solve,
)


class Room:
    """A room's local model built here from the world's arrays (room cells, then rim)."""

    def __init__(self, succ: np.ndarray, rooms: np.ndarray, room: int) -> None:
        inside = np.flatnonzero(rooms == room)
        rim = np.setdiff1d(np.unique(succ[inside]), inside)
        self.room = room
        self.cells = np.concatenate([inside, rim]).astype(np.int64)
        local = np.full(succ.shape[0], -1, dtype=np.int64)
        local[self.cells] = np.arange(self.cells.size)
        table = np.repeat(np.arange(self.cells.size)[:, None], succ.shape[1], axis=1)
        table[: inside.size] = local[succ[inside]]
        self.mdp = MDP.from_successors(table)
        self.rooms = rooms[self.cells]

    def hop(self, room2: int) -> Hop:
        goal = self.rooms == room2
        return Hop(self.mdp, goal, ~(goal | (self.rooms == self.room)), self.cells)


Walks = list[tuple[int, list[int]]]


def _room_walks(name: str, n: int, seed: int) -> tuple[dict[int, Room], Walks]:
    """Rooms of a world and ``n`` random walks over the room graph, each from a cell."""
    w = worlds.get(name)
    succ = np.asarray(w.successor_table(), dtype=np.int64)
    rooms = np.asarray(w.room_index, dtype=np.int64)
    adj: dict[int, set[int]] = {}
    for a in range(succ.shape[1]):
        for r1, r2 in zip(rooms.tolist(), rooms[succ[:, a]].tolist(), strict=True):
            if r1 != r2:
                adj.setdefault(r1, set()).add(r2)
    models = {r: Room(succ, rooms, r) for r in np.unique(rooms).tolist()}
    rng = np.random.default_rng(seed)
    walks = []
    for _ in range(n):
        cell = int(rng.integers(succ.shape[0]))
        path = [int(rooms[cell])]
        for _ in range(int(rng.integers(1, 6))):
            nxt = sorted(adj.get(path[-1], set()))
            if not nxt:
                break
            path.append(int(rng.choice(nxt)))
        walks.append((cell, path))
    return models, walks


@pytest.mark.parametrize("world", ["e1", "e2"])
@pytest.mark.parametrize("objective", ["steps", "paper"])
def test_chain_is_the_sequence_of_single_solves(world: str, objective: str) -> None:
    models, walks = _room_walks(world, 40, seed=3)
    for cell, path in walks:
        hops = [models[a].hop(b) for a, b in pairwise(path)]
        one = PlanStats(method="apmdp", objective=objective)
        seq = Solver(SolverSettings(objective), one)
        cells, actions, ends, failed = [cell], [], [], None
        for i, h in enumerate(hops):
            local = int(np.flatnonzero(h.cells == cells[-1])[0])
            r = seq.reach(h.mdp, h.goal, h.avoid, local)
            if r is None:
                failed = i
                break
            cells += [int(h.cells[s]) for s in r.states[1:]]
            actions += r.actions
            ends.append(len(cells) - 1)
        many = PlanStats(method="apmdp", objective=objective)
        chained = Solver(SolverSettings(objective), many)
        c = chained.reach_chain(hops, cell)
        assert (c.cells, c.actions, c.ends, c.failed, c.stopped) == (
            cells,
            actions,
            ends,
            failed,
            None,
        )
        for field in ("solves", "sweeps", "backups", "backups_paper", "converged"):
            assert getattr(many, field) == getattr(one, field), field
        assert many.sizes == one.sizes
        if many.solves:
            assert chained.last_start_value == seq.last_start_value


def test_chain_stops_where_asked_and_counts_nothing_there() -> None:
    models, walks = _room_walks("e2", 10, seed=5)
    cell, path = next((c, p) for c, p in walks if len(p) >= 3)
    hops = [models[a].hop(b) for a, b in pairwise(path)]
    full = Solver(SolverSettings(), PlanStats(method="apmdp", objective="steps"))
    c = full.reach_chain(hops, cell)
    assert c.failed is None and len(c.ends) == len(hops)
    # Stop before hop 1: hop 0 alone is solved, hop 1's start is where hop 0 ended.
    stats = PlanStats(method="apmdp", objective="steps")
    part = Solver(SolverSettings(), stats).reach_chain(
        hops, cell, stop_at=[None, np.array([c.cells[c.ends[0]]])] + [None] * (len(hops) - 2)
    )
    assert part.stopped == 1 and part.failed is None
    assert part.cells == c.cells[: c.ends[0] + 1] and stats.solves == 1
    # Resuming from there gives the rest.
    rest = Solver(SolverSettings(), stats).reach_chain(hops[1:], c.cells[c.ends[0]])
    assert part.cells + rest.cells[1:] == c.cells
    assert stats.backups == full.stats.backups
    # A hop with no goal state fails without a solve; the hops before it stay.
    empty = hops[1]._replace(goal=np.zeros_like(hops[1].goal))
    before = stats.solves
    failed = Solver(SolverSettings(), stats).reach_chain([hops[0], empty, *hops[2:]], cell)
    assert failed.failed == 1 and failed.stopped is None and stats.solves == before + 1
    assert failed.cells == c.cells[: c.ends[0] + 1] and failed.ends == c.ends[:1]


def _discounted(
    mdp: MDP,
    target: np.ndarray,
    avoid: np.ndarray,
    start: int,
    arrival: np.ndarray,
    gamma: float,
) -> SolveResult:
    """The paper's objective spelled out: discounted, its rewards built in numpy."""
    return solve(
        mdp,
        objective="discounted",
        target=target,
        avoid=avoid,
        start=start,
        arrival_reward=arrival,
        gamma=gamma,
        tol=1e-4,
        max_sweeps=50,
        order="bfs",
    )


def test_paper_rewards_in_the_core_are_bit_identical() -> None:
    w = worlds.get("e2")
    mdp = w.to_mdp(0.0)
    rng = np.random.default_rng(11)
    n = mdp.n_states
    for _ in range(10):
        target = _coin(rng, n) < 0.01
        avoid = (_coin(rng, n) < 0.2) & ~target
        start = int(rng.integers(n))
        arrival = np.full(n, -1.0)
        arrival[avoid] = -100.0
        arrival[target] = 100.0
        ref = _discounted(mdp, target, avoid, start, arrival, 0.99)
        got = solve(mdp, objective="paper", target=target, avoid=avoid, start=start)
        assert got.values.tobytes() == ref.values.tobytes()
        assert np.array_equal(got.policy, ref.policy)
        assert (got.sweeps, got.backups, got.backups_paper) == (
            ref.sweeps,
            ref.backups,
            ref.backups_paper,
        )
        assert got.plan == ref.plan
        # Another discount keeps the paper's rewards and settings (the discounted route).
        other = solve(mdp, objective="paper", target=target, avoid=avoid, start=start, gamma=0.9)
        ref9 = _discounted(mdp, target, avoid, start, arrival, 0.9)
        assert other.values.tobytes() == ref9.values.tobytes()


def test_options_and_names_are_the_cores() -> None:
    assert tuple(o.value for o in Objective) == _core.OBJECTIVES
    assert OBJECTIVES == _core.PLANNER_OBJECTIVES == ("steps", "paper")
    assert tuple(o.value for o in PlanObjective) == OBJECTIVES  # the planners' options
    steps, paper = _core.options("steps"), _core.options("paper")
    assert (DEFAULT_TOL, DEFAULT_MAX_SWEEPS) == (steps.tol, steps.max_sweeps) == (1e-10, 10**6)
    assert (PAPER_TOL, PAPER_MAX_SWEEPS) == (paper.tol, paper.max_sweeps) == (1e-4, 50)
    assert (PAPER_GAMMA, PAPER_GOAL_REWARD, PAPER_STAY_REWARD, PAPER_FAIL_REWARD) == (
        0.99,
        100.0,
        -1.0,
        -100.0,
    )
    assert steps.max_plan_steps == 100
    assert _core.options("paper", planner=True).max_plan_steps is None
    with pytest.raises(InvalidArgumentError, match="'min-cost'"):
        _core.options("min-cost")
    with pytest.raises(InvalidArgumentError, match="'reach', expected one of 'steps', 'paper'"):
        _core.options("reach", planner=True)


def _coin(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """``n`` uniform numbers in [0, 1)."""
    return np.asarray(rng.random(n), dtype=np.float64)


def _bfs_forward(succ: np.ndarray, start: int, terminal: NDArray[np.bool_]) -> np.ndarray:
    seen = np.zeros(succ.shape[0], dtype=bool)
    seen[start] = True
    queue = [start]
    while queue:
        s = queue.pop()
        if terminal[s]:
            continue
        for t in succ[s].tolist():
            if not seen[t]:
                seen[t] = True
                queue.append(t)
    return seen


def _bfs_backward(
    succ: np.ndarray, target: NDArray[np.bool_], through: NDArray[np.bool_]
) -> np.ndarray:
    seen = target.copy()
    changed = True
    while changed:
        grow = through & ~seen & seen[succ].any(axis=1)
        changed = bool(grow.any())
        seen |= grow
    return seen


def _completable_numpy(
    succ: np.ndarray, edges: list[tuple[NDArray[np.bool_], NDArray[np.bool_]]]
) -> list[np.ndarray]:
    """The numpy BFS of plan/apmdp.py ``_completable`` (before it moved into the core)."""
    n = succ.shape[0]
    dst = succ.reshape(-1)
    order = np.argsort(dst, kind="stable")
    pred_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=pred_ptr[1:])
    pred = order // succ.shape[1]
    out = [np.ones(n, dtype=bool)]
    for goal, stay in reversed(edges):
        w = goal & out[0]
        frontier = np.flatnonzero(w)
        while frontier.size:
            lo, hi = pred_ptr[frontier], pred_ptr[frontier + 1]
            counts = hi - lo
            base = lo - (np.cumsum(counts) - counts)
            idx = np.arange(int(counts.sum())) + np.repeat(base, counts)
            cand = np.unique(pred[idx])
            cand = cand[stay[cand] & ~w[cand]]
            w[cand] = True
            frontier = cand
        out.insert(0, w[succ].any(axis=1))
    return out


@pytest.mark.parametrize("world", ["e1", "e2"])
def test_reachability_matches_numpy_references(world: str) -> None:
    w = worlds.get(world)
    succ = np.asarray(w.successor_table(), dtype=np.int64)
    mdp = MDP.from_successors(w.successor_table())  # the int32 table, read in place
    assert np.array_equal(np.asarray(mdp.successors()), succ)
    rng = np.random.default_rng(7)
    n = succ.shape[0]
    for _ in range(10):
        start = int(rng.integers(n))
        terminal = _coin(rng, n) < 0.1
        assert np.array_equal(
            mdp.forward_reachable(start, terminal), _bfs_forward(succ, start, terminal)
        )
        target = _coin(rng, n) < 0.02
        through = _coin(rng, n) < 0.7
        assert np.array_equal(
            mdp.backward_reachable(target, through), _bfs_backward(succ, target, through)
        )
        edges = [
            (_coin(rng, n) < 0.05, _coin(rng, n) < 0.8) for _ in range(int(rng.integers(0, 4)))
        ]
        got = mdp.completable(edges)
        ref = _completable_numpy(succ, edges)
        assert len(got) == len(ref) == len(edges) + 1
        for g, r in zip(got, ref, strict=True):
            assert np.array_equal(g, r)
    everything = _bfs_forward(succ, int(w.start_index), np.zeros(n, dtype=bool))
    assert np.array_equal(dynamics.reachable(w.successor_table(), int(w.start_index)), everything)
    assert np.array_equal(
        dynamics.reachable(succ, int(w.start_index), mdp=w.to_mdp(0.0)), everything
    )


def test_bad_input_names_the_value() -> None:
    models, walks = _room_walks("e1", 5, seed=1)
    cell, path = next((c, p) for c, p in walks if len(p) >= 2)
    hop = models[path[0]].hop(path[1])
    solver = Solver(SolverSettings(), PlanStats(method="apmdp", objective="steps"))
    outside = int(np.setdiff1d(np.arange(104), hop.cells)[0])
    with pytest.raises(InvalidArgumentError, match=f"hop 0: its start cell {outside} "):
        solver.reach_chain([hop], outside)
    short = hop._replace(goal=hop.goal[:-1])
    with pytest.raises(InvalidArgumentError, match="hop 1: goal has length"):
        solver.reach_chain([hop, short], cell)
    with pytest.raises(InvalidArgumentError, match="stop_at has length 2, expected 1"):
        solver.reach_chain([hop], cell, stop_at=[None, None])
    with pytest.raises(InvalidArgumentError, match="objective is 'fast'"):
        _core.reach(hop.mdp._core, hop.goal, hop.avoid, 0, "fast")
    with pytest.raises(InvalidArgumentError, match="objective is 'discounted'"):
        _core.reach_chain([], 0, "discounted")
    mdp = hop.mdp
    with pytest.raises(InvalidArgumentError, match="start is 999"):
        mdp.forward_reachable(999)
    with pytest.raises(InvalidArgumentError, match="through has shape"):
        mdp.backward_reachable(hop.goal, hop.goal[:-1])
    with pytest.raises(InvalidArgumentError, match="edge 1: stay"):
        mdp.completable([(hop.goal, hop.avoid), (hop.goal, [1, 2])])
    # An empty chain is no solve and no plan step.
    c = solver.reach_chain([], cell)
    assert (c.cells, c.ends, c.failed, c.stopped) == ([cell], [], None, None)
