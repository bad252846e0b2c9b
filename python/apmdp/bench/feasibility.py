"""Exact feasibility of a task from a cell: breadth-first search over (cell, automaton state).

Vectorised with numpy (one array operation per BFS layer), so it stays cheap on worlds of
10^7 cells. Deterministic moves (the world's successor table) are what the benchmark's
worlds use; with slip the set of reachable product states is the same, since every
slip outcome is also a deterministic move.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Feasibility", "feasibility"]


@dataclass(frozen=True)
class Feasibility:
    """Whether a task can be done from a start cell, and the fewest moves if so.

    Attributes:
        status: ``"satisfied"`` (the start cell alone does it), ``"feasible"`` or
            ``"infeasible"``.
        length: the fewest moves of a plan (0 when satisfied, ``None`` when infeasible).
    """

    status: str
    length: int | None


def feasibility(world: Any, task: Any, *, start: int | None = None) -> Feasibility:
    """Search (cell, automaton state) from ``start`` for the task's accepting state.

    Args:
        world: the world.
        task: LTL text or a :class:`apmdp.ltl.Formula` over the world's propositions.
        start: the start cell's index (default ``world.start_index``).

    Returns:
        The :class:`Feasibility`; its length is the optimum every planner must meet or
        exceed.
    """
    from apmdp.plan.task import build_task

    data = build_task(world, task)
    succ = np.asarray(world.successor_table())
    letter = np.asarray(data.letter_of_cell, dtype=np.int64)
    delta = np.asarray(data.delta, dtype=np.int64)
    n = succ.shape[0]
    s0 = world.start_index if start is None else int(start)
    q = int(delta[data.q0, letter[s0]])
    if q == data.accepting:
        return Feasibility("satisfied", 0)
    if data.rejecting is not None and q == data.rejecting:
        return Feasibility("infeasible", None)
    size = delta.shape[0] * n
    seen = np.zeros(size, dtype=bool)
    # Scratch for removing duplicates without sorting: each new key writes its position,
    # and the one position that reads itself back is kept. Untouched pages stay unmapped.
    owner = np.empty(size, dtype=np.int32 if size < 2**31 else np.int64)
    frontier = np.array([q * n + s0], dtype=np.int64)
    seen[frontier] = True
    depth = 0
    while frontier.size:
        depth += 1
        cells = succ[frontier % n].ravel()
        states = np.repeat(frontier // n, succ.shape[1])
        nxt = delta[states, letter[cells]]
        if (nxt == data.accepting).any():
            return Feasibility("feasible", depth)
        if data.rejecting is not None:
            keep = nxt != data.rejecting
            cells, nxt = cells[keep], nxt[keep]
        keys = nxt * n + cells
        keys = keys[~seen[keys]]  # most successors of a wavefront are already seen
        pos = np.arange(keys.shape[0])
        owner[keys] = pos
        keys = keys[owner[keys] == pos]
        seen[keys] = True
        frontier = keys
    return Feasibility("infeasible", None)
