"""Per-call overhead of the planners' crossings into the core, measured side by side.

On a world's rooms (E1 by default: the tiny models AP-MDP solves per hop), each room's local
model (its cells, then the cells one move outside; built here from the world's arrays) and
"reach the next room, stay in this one" hops along random walks over the room graph:

1. ``Solver.reach`` per hop, ``steps`` and ``paper``. With ``--old PATH`` (a ``_core`` shared
   library built from the commit before the crossing changes, e.g. ``git archive 52a09f8~1``
   built with ``cargo build --release -p apmdp-py``) the old path runs in the same process
   beside the new one: the old binding's ``reach`` (its 8-tuple, the paper's reward array
   built per state in the binding, options restated) behind the old ``Solver.reach`` code.
2. ``Solver.reach_chain`` of k hops against k ``Solver.reach`` calls (the same hops, the same
   counts: checked), k = 1, 2, 4, 8.

Every figure is the best of ``--repeat`` rounds (old and new interleaved in each round), per
hop, in microseconds; ratios are old / new (> 1: the new path is faster). Timings on a
loaded machine are noisy: compare the ratios.

Usage: python benches/crossing.py [--world e1] [--old PATH] [--repeat 7] [--walks 200]
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import time
from collections.abc import Callable
from itertools import pairwise
from types import ModuleType
from typing import Any

import numpy as np

from apmdp import worlds
from apmdp.mdp import MDP
from apmdp.plan.context import context_of
from apmdp.plan.result import PlanStats
from apmdp.plan.solver import Hop, Solver, SolverSettings
from apmdp.solve import (
    DEFAULT_MAX_SWEEPS,
    DEFAULT_TOL,
    PAPER_FAIL_REWARD,
    PAPER_GAMMA,
    PAPER_GOAL_REWARD,
    PAPER_MAX_SWEEPS,
    PAPER_STAY_REWARD,
    PAPER_TOL,
)


class Rooms:
    """The local models of a world's rooms and random walks over the room graph.

    The planner's own room models (``context_of(world).local_room``) and the world's room
    graph (``world.hierarchy.graph(1)``), so the bench times the hops AP-MDP solves.
    """

    def __init__(self, world: str) -> None:
        w = worlds.get(world)
        ctx = context_of(w)
        self.n_cells = w.n_cells
        self.rooms = np.asarray(w.room_index, dtype=np.int64)
        self.tables: dict[int, np.ndarray] = {}
        self.cells: dict[int, np.ndarray] = {}
        self.mdps: dict[int, MDP] = {}
        for r in range(len(w.rooms)):
            local = ctx.local_room(r)
            self.tables[r] = np.ascontiguousarray(local.table, dtype=np.int32)
            self.cells[r] = np.asarray(local.cells, dtype=np.int64)
            self.mdps[r] = local.mdp
        self.adj: dict[int, list[int]] = {}
        for a, b in w.hierarchy.graph(1).edges.tolist():
            self.adj.setdefault(a, []).append(b)

    def hop(self, room: int, room2: int) -> Hop:
        local_rooms = self.rooms[self.cells[room]]
        goal = local_rooms == room2
        return Hop(self.mdps[room], goal, ~(goal | (local_rooms == room)), self.cells[room])

    def walks(self, n: int, k: int, seed: int) -> list[tuple[int, list[Hop]]]:
        """``n`` walks of ``k`` hops, each from a random cell (rooms without a way on end
        a walk early; such walks are dropped)."""
        rng = np.random.default_rng(seed)
        out: list[tuple[int, list[Hop]]] = []
        while len(out) < n:
            cell = int(rng.integers(self.n_cells))
            path = [int(self.rooms[cell])]
            for _ in range(k):
                nxt = self.adj.get(path[-1], [])
                if not nxt:
                    break
                path.append(int(rng.choice(nxt)))
            if len(path) == k + 1:
                out.append((cell, [self.hop(a, b) for a, b in pairwise(path)]))
        return out


def load_old(path: str) -> ModuleType:
    """The old ``_core`` extension from a file, beside the installed one."""
    loader = importlib.machinery.ExtensionFileLoader("apmdp_old._core", path)
    spec = importlib.util.spec_from_file_location("apmdp_old._core", path, loader=loader)
    assert spec is not None
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


class OldSolver:
    """The planners' ``Solver.reach`` as it was before the crossing changes (its code)."""

    def __init__(self, old: ModuleType, objective: str, stats: PlanStats) -> None:
        self.old = old
        self.stats = stats
        paper = objective == "paper"
        self._paper_rewards = (
            (PAPER_GOAL_REWARD, PAPER_STAY_REWARD, PAPER_FAIL_REWARD) if paper else None
        )
        self._gamma = PAPER_GAMMA
        self._tol = PAPER_TOL if paper else DEFAULT_TOL
        self._max_sweeps = PAPER_MAX_SWEEPS if paper else DEFAULT_MAX_SWEEPS
        self.models: dict[int, Any] = {}

    def reach(self, mdp: Any, target: np.ndarray, avoid: np.ndarray, start: int) -> Any:
        if target.dtype != np.bool_ or not target.flags.c_contiguous:
            target = np.ascontiguousarray(target, dtype=np.bool_)
        if avoid.dtype != np.bool_ or not avoid.flags.c_contiguous:
            avoid = np.ascontiguousarray(avoid, dtype=np.bool_)
        n_states = int(mdp.n_states)
        cap = max(1, n_states)
        t0 = time.perf_counter()
        raw = self.old.reach(
            mdp,
            target,
            avoid,
            start,
            paper=self._paper_rewards,
            gamma=self._gamma,
            tol=self._tol,
            max_sweeps=self._max_sweeps,
            max_plan_steps=cap,
            want_policy=False,
        )
        value, sweeps, backups, backups_paper, converged, n_cons, plan, _ = raw
        stats = self.stats
        seconds = stats.seconds
        seconds["solve"] = seconds.get("solve", 0.0) + (time.perf_counter() - t0)
        stats.solves += 1
        stats.sweeps += sweeps
        stats.backups += backups
        stats.backups_paper += backups_paper
        sizes = stats.sizes
        sizes["considered_states"] = sizes.get("considered_states", 0) + n_cons
        if not converged:
            stats.converged = False
        if plan is None:
            return None
        path, actions, reached = plan
        if not reached or not target[path[-1]]:
            return None
        return path, actions, value


def best_per_call(rounds: int, fns: dict[str, Callable[[], int]]) -> dict[str, float]:
    """Best time per unit of work (microseconds) of each function, interleaved per round."""
    best = {name: float("inf") for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            units = fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / units * 1e6)
    return best


def single_hops(
    rooms: Rooms, objective: str, walks: list[tuple[int, list[Hop]]], old: ModuleType | None
) -> dict[str, float]:
    """``Solver.reach`` on the first hop of every walk, new path (and old beside it)."""
    cases = []
    for cell, hops in walks:
        h = hops[0]
        cases.append((h, int(np.flatnonzero(h.cells == cell)[0])))
    new = Solver(SolverSettings(objective), PlanStats(method="apmdp", objective=objective))

    def run_new() -> int:
        for h, s in cases:
            new.reach(h.mdp, h.goal, h.avoid, s, nonempty=True)
        return len(cases)

    fns: dict[str, Callable[[], int]] = {"new": run_new}
    if old is not None:
        old_solver = OldSolver(old, objective, PlanStats(method="apmdp", objective=objective))
        old_mdps = {id(m): old.Mdp.from_successors(rooms.tables[r]) for r, m in rooms.mdps.items()}
        old_cases = [(old_mdps[id(h.mdp)], h, s) for h, s in cases]

        def run_old() -> int:
            for m, h, s in old_cases:
                old_solver.reach(m, h.goal, h.avoid, s)
            return len(old_cases)

        fns["old"] = run_old
    return best_per_call(ARGS.repeat, fns)


def chains(walks: list[tuple[int, list[Hop]]], objective: str) -> dict[str, float]:
    """``reach_chain`` of each walk against its hops as ``reach`` calls (per hop)."""
    settings = SolverSettings(objective)
    one, many = (PlanStats(method="apmdp", objective=objective) for _ in range(2))
    seq, chained = Solver(settings, one), Solver(settings, many)
    hops_total = sum(len(h) for _, h in walks)

    def run_seq() -> int:
        for cell, hops in walks:
            at = cell
            for h in hops:
                r = seq.reach(h.mdp, h.goal, h.avoid, int(np.flatnonzero(h.cells == at)[0]))
                if r is None:
                    break
                at = int(h.cells[r.states[-1]])
        return hops_total

    def run_chain() -> int:
        for cell, hops in walks:
            chained.reach_chain(hops, cell)
        return hops_total

    got = best_per_call(ARGS.repeat, {"reach x k": run_seq, "reach_chain": run_chain})
    assert (one.solves, one.backups, one.sweeps) == (many.solves, many.backups, many.sweeps)
    return got


def main() -> None:
    rooms = Rooms(ARGS.world)
    old = load_old(ARGS.old) if ARGS.old else None
    sizes = [m.n_states for m in rooms.mdps.values()]
    print(
        f"{ARGS.world}: {len(sizes)} rooms, local models of {min(sizes)}-{max(sizes)} states; "
        f"best of {ARGS.repeat} rounds, microseconds per hop"
    )
    for objective in ("steps", "paper"):
        walks1 = rooms.walks(ARGS.walks, 1, seed=1)
        t = single_hops(rooms, objective, walks1, old)
        line = f"  Solver.reach  {objective:5s}: new {t['new']:7.1f}"
        if "old" in t:
            line += f"  old {t['old']:7.1f}  old/new {t['old'] / t['new']:.2f}"
        print(line)
    for objective in ("steps", "paper"):
        for k in (1, 2, 4, 8):
            walks = rooms.walks(max(1, ARGS.walks // k), k, seed=k)
            t = chains(walks, objective)
            ratio = t["reach x k"] / t["reach_chain"]
            print(
                f"  chain k={k} {objective:5s}: reach x k {t['reach x k']:7.1f}  "
                f"reach_chain {t['reach_chain']:7.1f}  ratio {ratio:.2f}"
            )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="e1")
    parser.add_argument("--old", default=None, help="path to an old _core shared library")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--walks", type=int, default=200)
    ARGS = parser.parse_args()
    main()
