"""The independent check of a plan: replay its moves, evaluate the formula on the trace.

It uses neither automata nor the planners' data (nor their successor table): the moves
are replayed by the rule of ``World.step`` (a move out of bounds or into a wall stays),
all at once, with the world's free-cell search (``World.cell_indices``); a plan that
fails is replayed again move by move with ``World.step``, which words the reason. The
trace's labels are the world's own (``World.holds_at``, the truth of each of the
formula's propositions at the plan's cells), and the formula is evaluated by the lasso
evaluator of :mod:`apmdp.ltl` on the stutter word ``L(s0) ... L(sn) L(sn) ...`` (the
robot holds its final cell).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from apmdp.env.actions import ACTIONS, DELTAS
from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError
from apmdp.limits import format_value
from apmdp.ltl import parse
from apmdp.ltl.formula import Formula
from apmdp.ltl.lasso import holds_columns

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


_ACTION_IDS = {name: i for i, name in enumerate(ACTIONS)}


def _action_ids(actions: list[Any]) -> list[int] | None:
    """The actions' ids when every one is a name or an int id, else None."""
    ids = []
    for a in actions:
        i = _ACTION_IDS.get(a) if type(a) is str else a if type(a) is int else None
        if i is None or not 0 <= i < len(ACTIONS):
            return None
        ids.append(i)
    return ids


def _replayed(world: World, cells: list[Any], actions: list[Any]) -> npt.NDArray[np.int64] | None:
    """The free-cell indices of a plan that replays, decided on arrays, else None.

    Only plain arguments are decided here: cells as tuples of three ints, actions as
    names or int ids. Anything else, and every plan that fails, gives None (for
    :func:`replay`, which words the reason).
    """
    ids = _action_ids(actions)
    if ids is None or not cells or len(cells) != len(ids) + 1:
        return None
    for c in cells:
        if type(c) is not tuple or len(c) != 3 or not all(type(v) is int for v in c):
            return None
    at = np.asarray(cells, dtype=np.int64)
    moved = at[:-1] + DELTAS[ids]
    index = world.cell_indices(np.concatenate([at, moved]))
    here, there = index[: len(cells)], index[len(cells) :]
    if here[0] < 0:
        return None  # World.step raises on a start that is not a free cell
    nxt = np.where((there >= 0)[:, None], moved, at[:-1])
    return here if np.array_equal(nxt, at[1:]) else None


def replay(world: World, plan: object) -> str:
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


def check(world: World, plan: object, formula: Formula | str) -> CheckReport:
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
    cells, actions = _arguments(world, plan)
    index = _replayed(world, cells, actions)
    if index is None:
        reason = replay(world, plan)
        if reason:
            return CheckReport(False, False, False, reason)
        plain = [c for c in map(_cell, cells) if c is not None]  # replay checked them
        index = world.cell_indices(np.asarray(plain, dtype=np.int64).reshape(-1, 3))
    columns = {p: world.holds_at(p, index) for p in formula.propositions}
    ok = holds_columns(formula, columns, len(index) - 1)
    reason = "" if ok else f"the formula {formula} does not hold on the plan's trace"
    return CheckReport(ok, True, ok, reason)
