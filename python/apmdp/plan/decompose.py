"""AP-MDP's decomposition: automaton paths and the sub-problem of each edge.

A path is a simple path of the planning automaton from the initial state (after reading
the start cell's letter) to the accepting state, never through the rejecting state. Each
edge ``q -> q'`` of a path is a sub-problem: reach a cell whose letter is on the edge (the
goal guard) while every cell on the way has a letter of ``q``'s self-loop (the stay
guard). A state without a self-loop has an empty stay guard: the next step must take the
edge.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_CACHED_TABLES", "Edge", "Paths", "edge_guards", "simple_paths"]

#: Transition tables whose paths :func:`simple_paths` keeps (least recently used dropped).
MAX_CACHED_TABLES = 256
#: Paths by (table bytes, shape, dtype, initial, accepting, rejecting, bound).
_found: OrderedDict[tuple[object, ...], Paths] = OrderedDict()


@dataclass(frozen=True)
class Edge:
    """One automaton edge as a sub-problem: letter masks of its two guards.

    Attributes:
        source: the source state ``q``.
        target: the target state ``q'``.
        goal: bool[n_letters], letters that take the edge.
        stay: bool[n_letters], letters of ``q``'s self-loop (all ``False`` if none).
    """

    source: int
    target: int
    goal: np.ndarray
    stay: np.ndarray


def edge_guards(delta: np.ndarray, source: int, target: int) -> Edge:
    """The sub-problem of edge ``source -> target`` of a transition table.

    Args:
        delta: int[n_states, n_letters], ``q' = delta[q, letter]``.
        source: the edge's source state.
        target: the edge's target state (different from ``source``).

    Returns:
        The :class:`Edge` with its goal and stay letter masks.
    """
    row = np.asarray(delta[source])
    return Edge(source, target, row == target, row == source)


@dataclass(frozen=True)
class Paths:
    """The simple paths found, shortest (fewest edges) first (shared: immutable).

    Attributes:
        paths: each path as its states, initial first, accepting last.
        total: number of paths found (equal to ``len(paths)``).
        truncated: whether the bound stopped the enumeration before it was complete.
    """

    paths: tuple[tuple[int, ...], ...]
    total: int
    truncated: bool


def _targets(delta: np.ndarray) -> list[list[int]]:
    """Per state, its distinct successor states in increasing order (plain ints)."""
    return [sorted(set(row)) for row in np.asarray(delta).tolist()]


def _useful_states(targets: list[list[int]], accepting: int, rejecting: int | None) -> list[bool]:
    """States from which the accepting state is reachable avoiding the rejecting one."""
    n = len(targets)
    useful = [False] * n
    useful[accepting] = True
    changed = True
    while changed:
        changed = False
        for q in range(n):
            if useful[q] or q == rejecting:
                continue
            if any(useful[t] for t in targets[q]):
                useful[q] = True
                changed = True
    return useful


def _successors(
    targets: list[list[int]], q: int, useful: list[bool], rejecting: int | None
) -> list[int]:
    return [t for t in targets[q] if t != q and t != rejecting and useful[t]]


def simple_paths(
    delta: np.ndarray,
    initial: int,
    accepting: int,
    rejecting: int | None,
    *,
    max_paths: int | None = 1000,
) -> Paths:
    """Enumerate the simple paths from ``initial`` to ``accepting``.

    Enumeration is depth first in increasing target-state order (deterministic); the
    result is sorted by the number of edges (stable). States that cannot reach the
    accepting state are pruned, so every path found is complete.

    Args:
        delta: int[n_states, n_letters], the transition table.
        initial: the start state (the state after reading the start cell's letter).
        accepting: the accepting (absorbing) state.
        rejecting: the rejecting (absorbing) state, or ``None``.
        max_paths: stop after this many paths (``None``: no bound). A conjunction of n
            eventualities has more than n! paths, so unbounded enumeration can explode.

    The answer is kept for the :data:`MAX_CACHED_TABLES` transition tables asked about
    last (a task's automaton is the same in every planning call on it).

    Returns:
        The :class:`Paths`.
    """
    table = np.ascontiguousarray(delta)
    key = (table.tobytes(), table.shape, table.dtype.str, initial, accepting, rejecting, max_paths)
    hit = _found.get(key)
    if hit is not None:
        _found.move_to_end(key)
        return hit
    got = _simple_paths(table, initial, accepting, rejecting, max_paths)
    _found[key] = got
    if len(_found) > MAX_CACHED_TABLES:
        _found.popitem(last=False)
    return got


def _simple_paths(
    delta: np.ndarray, initial: int, accepting: int, rejecting: int | None, max_paths: int | None
) -> Paths:
    if initial == accepting:
        return Paths(((initial,),), 1, False)
    targets = _targets(delta)
    useful = _useful_states(targets, accepting, rejecting)
    if not useful[initial]:
        return Paths((), 0, False)
    found: list[list[int]] = []
    truncated = False

    def walk() -> Iterator[list[int]]:
        stack: list[tuple[list[int], Iterator[int]]] = [
            ([initial], iter(_successors(targets, initial, useful, rejecting)))
        ]
        on_path = {initial}
        while stack:
            path, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                on_path.discard(path[-1])
                continue
            if nxt in on_path:
                continue
            if nxt == accepting:
                yield [*path, nxt]
                continue
            on_path.add(nxt)
            stack.append(([*path, nxt], iter(_successors(targets, nxt, useful, rejecting))))

    for p in walk():
        if max_paths is not None and len(found) >= max_paths:
            truncated = True
            break
        found.append(p)
    found.sort(key=len)
    return Paths(tuple(tuple(p) for p in found), len(found), truncated)
