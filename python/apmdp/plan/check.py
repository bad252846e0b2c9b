"""The independent check of a plan: replay its moves, evaluate the formula on the trace.

It uses neither automata nor the planners' data: the world's own ``step`` and ``label``
and the lasso evaluator of :mod:`apmdp.ltl`. The trace is the stutter word
``L(s0) ... L(sn) L(sn) ...`` (the robot holds its final cell).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.limits import format_value
from apmdp.ltl import holds, parse
from apmdp.ltl.formula import Formula

__all__ = ["CheckReport", "check", "replay"]


@dataclass(frozen=True)
class CheckReport:
    """Outcome of :func:`check`.

    Attributes:
        ok: the moves replay to the plan's cells and the formula holds on the trace.
        replay_ok: the moves replay to the plan's cells.
        holds: the formula holds on the replayed trace (``False`` if the replay failed).
        reason: why the check failed (empty when ``ok``).
    """

    ok: bool
    replay_ok: bool
    holds: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


def _arguments(world: object, plan: object) -> tuple[list[Any], list[Any]]:
    """The plan's cells and actions as lists, or an error for arguments of the wrong type."""
    if not isinstance(world, World):
        raise InvalidArgumentError(
            f"world is {format_value(world)}, expected an apmdp World to check the plan in"
        )
    cells, actions = getattr(plan, "cells", None), getattr(plan, "actions", None)
    for name, value in (("cells", cells), ("actions", actions)):
        if not isinstance(value, Iterable) or isinstance(value, (str, bytes)):
            raise InvalidArgumentError(
                f"plan is {format_value(plan)}, expected a PlanResult (or anything with "
                f"cells and actions); its {name} are {format_value(value)}"
            )
    return list(cells), list(actions)  # type: ignore[arg-type]


def _cell(c: object) -> tuple[int, int, int] | None:
    """A plan's cell as integers, or ``None`` when it is not three integers (no rounding)."""
    if not isinstance(c, Iterable) or isinstance(c, (str, bytes)):
        return None
    values = list(c)
    ok = len(values) == 3 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in values
    )
    return (int(values[0]), int(values[1]), int(values[2])) if ok else None


def replay(world: Any, plan: Any) -> str:
    """Replay a plan's moves with ``world.step``; the reason it fails, or ``""``.

    Args:
        world: the world.
        plan: anything with ``cells`` (the start first) and ``actions``.

    Returns:
        An empty string when every move leads to the plan's next cell.

    Raises:
        InvalidArgumentError: ``world`` is not a :class:`~apmdp.World`, or ``plan`` has no
            ``cells`` and ``actions``.
    """
    raw_cells, actions = _arguments(world, plan)
    cells: list[tuple[int, int, int]] = []
    for i, raw in enumerate(raw_cells):
        c = _cell(raw)
        if c is None:
            return f"cell {i} of the plan, {format_value(raw)}, is not three integers"
        cells.append(c)
    if not cells:
        return "the plan has no cells (not even a start)"
    if len(cells) != len(actions) + 1:
        return f"the plan has {len(cells)} cells for {len(actions)} actions (expected one more)"
    at = cells[0]
    for i, action in enumerate(actions):
        nxt = tuple(int(v) for v in world.step(at, action))
        if nxt != cells[i + 1]:
            return f"move {i} ({action!r} from {at}) leads to {nxt}, the plan says {cells[i + 1]}"
        at = nxt
    return ""


def check(world: Any, plan: Any, formula: Formula | str) -> CheckReport:
    """Check a plan independently of the planner that made it.

    Args:
        world: the world the plan is for.
        plan: a :class:`~apmdp.plan.result.PlanResult` (or anything with ``cells`` and
            ``actions``); ``cells[0]`` is the start.
        formula: the task, as a formula or LTL text.

    Returns:
        A :class:`CheckReport` (truthy when the plan is valid).

    Raises:
        InvalidArgumentError: ``world`` is not a :class:`~apmdp.World`, ``plan`` has no
            ``cells`` and ``actions``, or ``formula`` is neither a Formula nor text.
        ParseError: ``formula`` is text that does not parse.
    """
    if isinstance(formula, str):
        formula = parse(formula)
    if not isinstance(formula, Formula):
        raise InvalidArgumentError(
            f"formula is {format_value(formula)}, expected an apmdp Formula or LTL text"
        )
    reason = replay(world, plan)
    if reason:
        return CheckReport(False, False, False, reason)
    cells = [c for c in map(_cell, plan.cells) if c is not None]  # replay checked them
    labels = [frozenset(world.label(c)) for c in cells]
    ok = holds(formula, labels, [labels[-1]])
    reason = "" if ok else f"the formula {formula} does not hold on the plan's trace"
    return CheckReport(ok, True, ok, reason)
