"""Turning a task (LTL text, a Formula or a PlanningAutomaton) into planning data.

The automaton's alphabet is the world's: the distinct label sets of its cells projected
onto the task's propositions (``world.letters``). Everything the planners need from it is
flattened here into :class:`TaskData`: the transition table over letter ids, the letter of
every cell, and the initial, accepting and rejecting states.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from apmdp.errors import InvalidArgumentError
from apmdp.limits import format_value
from apmdp.ltl import (
    DEFAULT_MAX_STATES,
    DEFAULT_TIME_LIMIT,
    Formula,
    PlanningAutomaton,
    parse,
    to_automaton,
)
from apmdp.ltl.automaton import check_max_states
from apmdp.ltl.budget import Deadline, running

__all__ = ["TaskData", "prepare_task"]


@dataclass(frozen=True)
class TaskData:
    """A task ready for planning on one world.

    Attributes:
        formula: the task's formula (``None`` when given only as an automaton).
        automaton: the planning automaton over the world's letters.
        delta: int32[n_states, n_letters], ``q' = delta[q, letter]``.
        letter_of_cell: int32[n_cells], the letter id of every free cell.
        q0: the automaton's initial state (before reading any cell).
        accepting: the accepting (absorbing) state.
        rejecting: the rejecting (absorbing) state, or ``None``.
    """

    formula: Formula | None
    automaton: Any
    delta: np.ndarray
    letter_of_cell: np.ndarray
    q0: int
    accepting: int
    rejecting: int | None

    @property
    def text(self) -> str:
        """The task as LTL text (Spot syntax)."""
        if self.formula is not None:
            return str(self.formula)
        return str(getattr(self.automaton, "formula", "") or "<automaton>")

    def q_after(self, cell: int, q: int | None = None) -> int:
        """The state after reading ``cell``'s letter from ``q`` (default: ``q0``)."""
        return int(self.delta[self.q0 if q is None else q, self.letter_of_cell[cell]])


def prepare_task(
    world: Any,
    task: Any,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> TaskData:
    """Parse and translate ``task`` over ``world``'s letters.

    An automaton built over another alphabet (for instance every subset of its
    propositions) is re-indexed onto the world's letters.

    Args:
        world: the world to plan in.
        task: LTL text, a :class:`~apmdp.ltl.Formula` or a planning automaton.
        max_states: the translation's state budget (see :func:`apmdp.ltl.to_automaton`).
        time_limit: the translation's time budget in seconds (parsing included), or None.

    Returns:
        The :class:`TaskData`.

    Raises:
        ParseError: if the text does not parse.
        UnknownPropositionError: if the task names propositions the world lacks.
        InvalidArgumentError: if ``task`` is none of the accepted kinds, or a budget is
            malformed.
        AutomatonTooLargeError: past ``max_states`` or ``time_limit``
            (:class:`~apmdp.errors.AutomatonTimeLimitError`).
    """
    check_max_states(max_states)
    deadline = Deadline.after(time_limit)
    with running(deadline):
        return _prepare_task(world, task, max_states, deadline)


def _prepare_task(world: Any, task: Any, max_states: int, deadline: Deadline | None) -> TaskData:
    if isinstance(task, str):
        task = parse(task)
    formula: Formula | None
    if isinstance(task, Formula):
        formula = task
        props = sorted(formula.propositions)
        world.check_propositions(props)
        letters, letter_of_cell = world.letters(props)
        remaining = None if deadline is None else max(0.0, deadline.remaining())
        automaton = to_automaton(formula, letters, max_states=max_states, time_limit=remaining)
        delta = np.asarray(automaton.delta)
    elif isinstance(task, PlanningAutomaton):
        automaton = task
        formula = automaton.formula
        props = sorted(automaton.propositions)
        world.check_propositions(props)
        letters, letter_of_cell = world.letters(props)
        columns = [automaton.letter_id(letter) for letter in letters]
        delta = np.asarray(automaton.delta)[:, columns]
    else:
        raise InvalidArgumentError(
            f"a task is LTL text, a Formula or a PlanningAutomaton, got {type(task).__name__} "
            f"{format_value(task)}"
        )
    return TaskData(
        formula=formula,
        automaton=automaton,
        delta=np.ascontiguousarray(delta, dtype=np.int32),
        letter_of_cell=np.ascontiguousarray(letter_of_cell, dtype=np.int32),
        q0=int(automaton.initial),
        accepting=int(automaton.accepting),
        rejecting=None if automaton.rejecting is None else int(automaton.rejecting),
    )
