"""AP-MDP's sub-problems as data, and the plan segments that answer them.

A sub-problem is "from ``start``, reach a ``goal`` cell, every cell before it a ``stay``
cell", posed at a ``level`` of the hierarchy. :class:`SubProblem` is that question as a
frozen value: it is its own memo key (a planning call answers each one once) and says
which kind it is by what its ``goal`` and ``stay`` describe:

- guards (level 0, and the cells a refinement keeps to): a guard's key
  (:attr:`apmdp.plan.guards.Guard.key`);
- an abstract plan at level ``L >= 1``: the goal and stay blocks of level ``L``
  (:func:`blocks_key`, with the stay guard's key when the level does not determine it);
- one abstract action ``b -> b2`` of level ``L``, refined at ``L - 1``: :func:`block_key`
  of ``b2`` and of ``b`` (with the stay guard's key when it has holes).
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import NamedTuple

import numpy as np

__all__ = ["Segment", "SubProblem", "block_key", "blocks_key"]


class SubProblem(NamedTuple):
    """Reach ``goal`` from ``start`` through ``stay``, at ``level`` (a memo key).

    Immutable (a named tuple: built and hashed many times per planning call, cheaper
    than a frozen dataclass).

    Attributes:
        level: the level it is solved at (0: the cells).
        start: the start cell (already read by the automaton).
        goal: what the goal cells are (a guard key, blocks, one block).
        stay: what the stay cells are, likewise.
    """

    level: int
    start: int
    goal: Hashable
    stay: Hashable


def blocks_key(blocks: np.ndarray) -> bytes:
    """A bool mask over the blocks of one level, as a memo key."""
    return blocks.tobytes()


def block_key(level: int, block: int, holes: Hashable = None) -> tuple[str, int, int, Hashable]:
    """One block of ``level`` (optionally only the cells of a guard), as a memo key."""
    return ("block", level, block, holes)


class Segment:
    """A piece of plan: cells (indices, the start first) and action ids between them.

    Immutable by convention (a slotted class: cheaper to build than a frozen dataclass).
    """

    __slots__ = ("actions", "cells")

    def __init__(self, cells: tuple[int, ...], actions: tuple[int, ...]) -> None:
        self.cells = cells
        self.actions = actions

    @property
    def end(self) -> int:
        """The last cell."""
        return self.cells[-1]

    def __add__(self, other: Segment) -> Segment:
        assert self.cells[-1] == other.cells[0]
        return Segment(self.cells + other.cells[1:], self.actions + other.actions)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Segment):
            return NotImplemented
        return self.cells == other.cells and self.actions == other.actions

    def __hash__(self) -> int:
        return hash((self.cells, self.actions))

    def __repr__(self) -> str:
        return f"Segment(cells={self.cells!r}, actions={self.actions!r})"


#: What a planning call's memo maps sub-problems to (``None``: no plan).
Memo = dict[SubProblem, "Segment | None"]
