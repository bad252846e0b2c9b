"""Deterministic transition tables: minimisation, renumbering, reachability.

Each operation comes twice, with the same results: on numpy arrays (:func:`minimise`,
:func:`renumber`, :func:`can_reach`), for large tables, and on lists of rows
(:func:`minimise_rows`, :func:`renumber_rows`, :func:`can_reach_rows`), for the small
tables of most tasks, where numpy's per-call overhead is most of the work.
:func:`is_small` says which a table is. Every loop checks the calling thread's active
deadline (:func:`apmdp.ltl.budget.tick`) once per round, so a minimisation under a time
budget stops soon after it.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np
import numpy.typing as npt

from apmdp.ltl.budget import tick

__all__ = [
    "can_reach",
    "can_reach_rows",
    "is_small",
    "minimise",
    "minimise_rows",
    "renumber",
    "renumber_rows",
]

IntArray = npt.NDArray[np.int64]
Rows = Sequence[Sequence[int]]

#: Largest table (states x letters) that the list versions handle.
SMALL_TABLE = 4096


def is_small(n_states: int, n_letters: int) -> bool:
    """Whether a table this size is handled with lists (numpy's overhead would dominate)."""
    return n_states * n_letters <= SMALL_TABLE


def minimise(delta: npt.NDArray[np.integer], labels: npt.NDArray[np.integer]) -> IntArray:
    """Moore partition refinement: the coarsest stable partition finer than ``labels``.

    Args:
        delta: successor table ``[n_states, n_letters]``.
        labels: per-state output class (states with different labels never merge).

    Returns:
        A class id per state (ids ``0 .. k-1``).
    """
    _, cls = np.unique(labels, return_inverse=True)
    cls = cls.ravel().astype(np.int64)
    k = int(cls.max()) + 1 if cls.size else 0
    while True:
        tick()
        sig = np.column_stack([cls, cls[delta]])
        _, new = np.unique(sig, axis=0, return_inverse=True)
        new = new.ravel().astype(np.int64)
        k2 = int(new.max()) + 1
        if k2 == k:
            return new
        cls, k = new, k2


def row_labels(rows: npt.NDArray[np.generic]) -> IntArray:
    """A class id per row of a 2-D array (equal rows, equal ids)."""
    _, ids = np.unique(rows, axis=0, return_inverse=True)
    return ids.ravel().astype(np.int64)


def renumber(
    delta: npt.NDArray[np.integer], start: int, keep: tuple[int, ...] = ()
) -> tuple[IntArray, IntArray]:
    """Breadth-first order from ``start`` (then ``keep`` states if unreached).

    Returns:
        ``(order, new_id)``: ``order[i]`` is the old state of new state ``i``; ``new_id``
        maps old states to new ids (-1 for dropped, unreachable states).
    """
    n = delta.shape[0]
    new_id = np.full(n, -1, dtype=np.int64)
    order = [start]
    new_id[start] = 0
    frontier = np.asarray([start], dtype=np.int64)
    while frontier.size:
        tick()
        succ = delta[frontier].ravel()
        _, first = np.unique(succ, return_index=True)
        cand = succ[np.sort(first)]
        fresh = cand[new_id[cand] < 0]
        new_id[fresh] = np.arange(len(order), len(order) + fresh.size)
        order.extend(int(x) for x in fresh)
        frontier = fresh
    for q in keep:
        if new_id[q] < 0:
            new_id[q] = len(order)
            order.append(q)
    return np.asarray(order, dtype=np.int64), new_id


def can_reach(
    delta: npt.NDArray[np.integer], targets: npt.NDArray[np.bool_]
) -> npt.NDArray[np.bool_]:
    """States from which some target state is reachable (targets included)."""
    n = delta.shape[0]
    # Reverse edges, then a breadth-first search backwards from the targets.
    src = np.repeat(np.arange(n), delta.shape[1])
    dst = delta.ravel()
    order = np.argsort(dst, kind="stable")
    src, dst = src[order], dst[order]
    starts = np.searchsorted(dst, np.arange(n + 1))
    reach = targets.copy()
    frontier = np.flatnonzero(reach)
    while frontier.size:
        tick()
        preds = np.concatenate([src[starts[q] : starts[q + 1]] for q in frontier])
        preds = np.unique(preds)
        fresh = preds[~reach[preds]]
        reach[fresh] = True
        frontier = fresh
    return reach


# ------------------------------------------------------------- the same on lists of rows


def minimise_rows(rows: Rows, labels: Sequence[Hashable]) -> list[int]:
    """:func:`minimise` on lists: a class id per state (ids ``0 .. k-1``, any order)."""
    ids: dict[Hashable, int] = {}
    cls = [ids.setdefault(x, len(ids)) for x in labels]
    k = len(ids)
    while True:
        tick()
        sig: dict[tuple[int, ...], int] = {}
        new = [
            sig.setdefault((c, *[cls[x] for x in row]), len(sig))
            for c, row in zip(cls, rows, strict=True)
        ]
        if len(sig) == k:
            return new
        cls, k = new, len(sig)


def renumber_rows(
    rows: Rows, start: int, keep: tuple[int, ...] = ()
) -> tuple[list[int], list[int]]:
    """:func:`renumber` on lists: ``(order, new_id)``, the same breadth-first order."""
    new_id = [-1] * len(rows)
    new_id[start] = 0
    order = [start]
    i = 0
    while i < len(order):
        tick()
        for q in rows[order[i]]:
            if new_id[q] < 0:
                new_id[q] = len(order)
                order.append(q)
        i += 1
    for q in keep:
        if new_id[q] < 0:
            new_id[q] = len(order)
            order.append(q)
    return order, new_id


def can_reach_rows(rows: Rows, targets: Sequence[bool]) -> list[bool]:
    """:func:`can_reach` on lists: the states from which a target is reachable."""
    preds: list[list[int]] = [[] for _ in rows]
    for q, row in enumerate(rows):
        for q2 in row:
            preds[q2].append(q)
    reach = list(targets)
    stack = [q for q, t in enumerate(reach) if t]
    while stack:
        tick()
        for p in preds[stack.pop()]:
            if not reach[p]:
                reach[p] = True
                stack.append(p)
    return reach
