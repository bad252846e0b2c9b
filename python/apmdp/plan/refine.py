"""How an abstract plan is refined one level down: one strategy object per ``refine`` mode.

An abstract plan at level ``L`` is a sequence of blocks ``b0 -> ... -> bk`` (the last a
goal block). A :class:`Refinement` turns it into a plan one level down:

- :class:`HopRefinement` (``refine="hop"``, the reference's): one sub-problem per abstract
  action, "reach ``b(i+1)``, stay in ``b(i)``", each solved at ``L - 1`` from where the
  previous one ended (a room's hops on the room's own small model);
- :class:`CorridorRefinement` (``refine="corridor"``): one sub-problem "reach the goal, stay
  in ``b0 ... b(k-1)``": fewer solves, more backups, and a plan never longer than the hops'.

``None`` means the refinement found no plan; the level solver then solves the
sub-problem one level down.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import pairwise
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from apmdp.plan.guards import Guard, LetterGuard, MaskGuard
from apmdp.plan.options import Refine
from apmdp.plan.subproblem import Segment

if TYPE_CHECKING:
    from apmdp.plan.levels import LevelSolver

__all__ = ["AbstractPlan", "CorridorRefinement", "HopRefinement", "Refinement", "refinement"]

#: ``(stay, goal)`` of a sub-problem whose stay guard the level's blocks do not determine.
Holes = tuple[Guard, Guard] | None


class AbstractPlan(NamedTuple):
    """An abstract plan to refine (a named tuple: one per abstract solve).

    Attributes:
        level: its level (>= 1).
        start: the start cell, in ``blocks[0]``.
        blocks: its blocks, the start's first, a goal block last.
        holes: ``(stay, goal)`` when the level does not determine the stay guard.
        cells: returns the sub-problem's ``(goal, stay)`` guards.
    """

    level: int
    start: int
    blocks: list[int]
    holes: Holes
    cells: Callable[[], tuple[Guard, Guard]]


class Refinement(Protocol):
    """Refines an abstract plan one level down (see the module's description)."""

    #: The ``refine`` mode it implements.
    mode: Refine

    def refine(self, levels: LevelSolver, plan: AbstractPlan) -> Segment | None:
        """The plan from ``plan.start`` along ``plan.blocks``, one level down.

        Args:
            levels: the level solver (it solves the sub-problems one level down).
            plan: the abstract plan.
        """
        ...


class HopRefinement:
    """One sub-problem per abstract action: "reach the next block, stay in this one"."""

    mode = Refine.HOP

    def refine(self, levels: LevelSolver, plan: AbstractPlan) -> Segment | None:
        """The abstract actions' refinements, concatenated (see :class:`Refinement`)."""
        if plan.level == 1 and plan.holes is None:
            return levels.room_hops(plan.start, plan.blocks)
        seg = Segment((plan.start,), ())
        for b, b2 in pairwise(plan.blocks):
            part = levels.hop(plan.level, seg.end, b, b2, plan.holes)
            if part is None:
                return None
            seg = seg + part
        return seg


class CorridorRefinement:
    """One sub-problem: "reach the goal through the abstract plan's blocks"."""

    mode = Refine.CORRIDOR

    def refine(self, levels: LevelSolver, plan: AbstractPlan) -> Segment | None:
        """The corridor's sub-problem, one level down (see :class:`Refinement`)."""
        goal, stay = plan.cells()
        h = levels.h
        corridor = np.zeros(h.n_blocks(plan.level), dtype=bool)
        corridor[plan.blocks[:-1]] = True
        inner: Guard
        if isinstance(stay, LetterGuard) and stay.within is None:
            # The stay letters inside the corridor's blocks: answered per block, with no
            # mask over the world (issue 14: abstract sub-problems stay block-sized).
            inner = stay.restricted(plan.level, corridor, stay.letters)
        else:
            inner = MaskGuard(h, corridor[h.block_of_cell(plan.level)] & stay.mask)
        return levels.below(plan.level - 1, plan.start, goal, inner)


_STRATEGIES: dict[Refine, Refinement] = {
    Refine.HOP: HopRefinement(),
    Refine.CORRIDOR: CorridorRefinement(),
}


def refinement(mode: Refine | str) -> Refinement:
    """The strategy of a ``refine`` mode (``"hop"`` or ``"corridor"``).

    Raises:
        ValueError: an unknown mode.
    """
    got = _STRATEGIES.get(mode)  # type: ignore[arg-type]
    return got if got is not None else _STRATEGIES[Refine(mode)]
