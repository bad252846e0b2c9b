"""A task built once for a world: the formula, its planning automaton and the arrays.

``apmdp.task(world, spec)`` (:func:`build_task`) turns LTL text, a
:class:`~apmdp.ltl.Formula` or a :class:`~apmdp.ltl.PlanningAutomaton` into a frozen
:class:`Task`. The automaton's alphabet is the world's: the distinct label sets of its
cells projected onto the task's propositions (``world.letters``). Everything the planners
need is flattened into the Task: the transition table over letter ids and the initial,
accepting and rejecting states. The letter of every cell (:attr:`Task.letter_of_cell`, a
world-sized array: 400 MB at 10^8 cells) is built only when asked (P-MDP, a level-0 solve
over the whole world); the letters of a few cells (:meth:`Task.letters_at`) come from the
world's letter layout without it. :func:`apmdp.plan` takes a Task (and
makes one from text, a Formula or an automaton), so a task planned many times (the drone's
re-plans, a benchmark's repeats) is parsed and translated once.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from apmdp.env.world import World
from apmdp.errors import CellError, InvalidArgumentError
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
from apmdp.plan.letters import KEPT_CELLS, layout_of

__all__ = ["Task", "TaskSpec", "build_task", "check_world"]

_Array = npt.NDArray[np.int32]


@dataclass(frozen=True, eq=False)
class Task:
    """A task ready for planning on one world (build it with :func:`apmdp.task`).

    Attributes:
        formula: the task's formula (``None`` when given as an automaton without one).
        automaton: the planning automaton (over the world's letters when built from a
            formula; an automaton given over another alphabet keeps it, and ``delta`` is
            re-indexed onto the world's letters).
        world: the world it was built for (or bound to, by :meth:`for_world`).
        propositions: the task's propositions, sorted.
        letters: the world's letters over ``propositions`` (``delta``'s columns).
        delta: int32[n_states, n_letters], ``q' = delta[q, letter]`` (read-only).
        q0: the automaton's initial state (before reading any cell).
        accepting: the accepting (absorbing) state.
        rejecting: the rejecting (absorbing) state, or ``None``.
    """

    formula: Formula | None
    automaton: PlanningAutomaton
    world: World
    propositions: tuple[str, ...]
    letters: tuple[frozenset[str], ...]
    delta: _Array
    q0: int
    accepting: int
    rejecting: int | None
    #: The labelling array, kept once built on worlds of at most ``KEPT_CELLS`` cells.
    _letter_of_cell: _Array | None = field(default=None, init=False, repr=False, compare=False)
    #: Its copies bound to other worlds (:meth:`for_world`), by ``id(world)``, held weakly.
    _bound: weakref.WeakValueDictionary[int, Task] = field(
        default_factory=weakref.WeakValueDictionary, init=False, repr=False, compare=False
    )

    @property
    def letter_of_cell(self) -> _Array:
        """int32[n_cells], the letter id of every free cell (read-only; world-sized).

        Built on first use from the world's labelling cache (``world.letters``) and kept
        with the task only on worlds of at most :data:`~apmdp.plan.letters.KEPT_CELLS`
        cells; AP-MDP reads a few cells' letters (:meth:`letters_at`) instead.
        """
        got = self._letter_of_cell
        if got is not None:
            return got
        got = np.ascontiguousarray(self.world.letters(self.propositions)[1], dtype=np.int32)
        if got.shape[0] <= KEPT_CELLS:
            object.__setattr__(self, "_letter_of_cell", got)
        return got

    def letters_at(self, cells: npt.ArrayLike) -> _Array:
        """int32 letter ids of some free cells (shaped like ``cells``), no world-sized array.

        Args:
            cells: free-cell indices: an int, or an array-like of ints (no bool, no float:
                never rounded), each in ``0..world.n_cells-1``.

        Returns:
            ``letter_of_cell[cells]``, read from the world's letter layout on large worlds.

        Raises:
            CellError: a value is not an int, or not a free-cell index of the world.
        """
        return self._letters_at(self._cell_indices(cells))

    def _cell_index(self, cell: object) -> int:
        """``cell`` as a free-cell index of the world, or a :class:`CellError` naming it."""
        if type(cell) is int and 0 <= cell < self.world.n_cells:  # the common case, cheaply
            return cell
        if not _is_index(cell) or not 0 <= cell < self.world.n_cells:  # type: ignore[operator]
            raise CellError(
                f"cell is {format_value(cell)}, expected a free-cell index of the world "
                f"{format_value(self.world.name)} (an int in 0..{self.world.n_cells - 1}; "
                "world.index_of(cell) is the index of a cell (x, y, z))"
            )
        return int(cell)  # type: ignore[call-overload]

    def _cell_indices(self, cells: object) -> npt.NDArray[np.int64]:
        """``cells`` as an int64 array of free-cell indices, or a :class:`CellError`."""
        if isinstance(cells, np.ndarray) and cells.dtype.kind in "iu":
            arr = cells
        else:
            raw = np.asarray(cells, dtype=object)  # a ragged sequence has lists in it
            bad = next((v for v in raw.flat if not _is_index(v)), raw)
            if bad is not raw:
                raise CellError(
                    f"cells has {format_value(bad)}, expected free-cell indices (ints, no "
                    f"bool or float) of the world {format_value(self.world.name)}"
                )
            arr = raw.astype(np.int64)
        n = self.world.n_cells
        if arr.size and (int(arr.min()) < 0 or int(arr.max()) >= n):
            flat = arr.reshape(-1)
            bad_index = int(flat[np.flatnonzero((flat < 0) | (flat >= n))[0]])
            raise CellError(
                f"cell index {format_value(bad_index)} is not a free-cell index of the world "
                f"{format_value(self.world.name)} (an int in 0..{n - 1})"
            )
        return arr.astype(np.int64, copy=False)

    def _letters_at(self, idx: npt.NDArray[np.int64] | int) -> _Array:
        """:meth:`letters_at` of indices already checked (the planners' own)."""
        if self._letter_of_cell is not None or self.world.n_cells <= KEPT_CELLS:
            return self.letter_of_cell[idx]
        layout = layout_of(self.world, self.propositions)
        if layout is None:
            return self.letter_of_cell[idx]
        return layout.letter_of(np.asarray(idx), self.world.room_index)

    @property
    def text(self) -> str:
        """The task as LTL text (Spot syntax), ``<automaton>`` without a formula."""
        if self.formula is not None:
            return str(self.formula)
        return "<automaton>"

    @property
    def n_states(self) -> int:
        """The automaton's number of states."""
        return int(self.delta.shape[0])

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return (
            f"Task({format_value(self.text)}, world={format_value(self.world.name)}, "
            f"states={self.n_states}, letters={len(self.letters)})"
        )

    def q_after(self, cell: int, q: int | None = None) -> int:
        """The state after reading ``cell``'s letter (a free-cell index) from ``q``.

        Args:
            cell: the free-cell index read.
            q: the state before it (default: ``q0``, so ``q_after(start)`` is the state a
                plan from ``start`` begins in).

        Returns:
            The next state.

        Raises:
            CellError: ``cell`` is not an int free-cell index of the world.
            InvalidArgumentError: ``q`` is not a state of the task.
        """
        state = self.q0 if q is None else self.check_state(q, "q")
        return int(self.delta[state, self._letters_at(self._cell_index(cell))])

    def run(self, cells: list[int], q: int | None = None) -> int:
        """The state after reading the letters of ``cells`` (free-cell indices) from ``q``.

        Args:
            cells: the cells read, in order.
            q: the state before the first (default: ``q0``).

        Returns:
            The state after the last (``q`` itself for no cells).

        Raises:
            CellError: a cell is not an int free-cell index of the world.
            InvalidArgumentError: ``q`` is not a state of the task.
        """
        state = self.q0 if q is None else self.check_state(q, "q")
        return self._run(self._cell_indices(cells), state)

    def _run(self, cells: npt.NDArray[np.int64], state: int) -> int:
        """:meth:`run` of indices and a state already checked."""
        for letter in self._letters_at(cells).tolist():
            state = int(self.delta[state, letter])
        return state

    def check_state(self, state: object, what: str = "start_state") -> int:
        """``state`` as an automaton state of this task, or an error naming it.

        Raises:
            InvalidArgumentError: it is not an int in ``[0, n_states)``.
        """
        if not _is_index(state) or not 0 <= state < self.n_states:  # type: ignore[operator]
            raise InvalidArgumentError(
                f"{what} is {format_value(state)}, expected an automaton state of the task "
                f"{format_value(self.text)} (an int in 0..{self.n_states - 1})"
            )
        return int(state)  # type: ignore[call-overload]

    def for_world(self, world: World) -> Task:
        """This task for ``world``: itself on its own world, else a copy bound to ``world``.

        A task fits another world when that world's letter layout over the task's
        propositions (``world.letter_layout``) is its own world's: the same letters in the
        same order, the same letter in every room and at every cell named on its own (a
        world loaded again from its file, a copy). The comparison is O(rooms), without a
        pass over the cells (past :data:`~apmdp.plan.letters.MAX_LAYOUT_PROPS`
        propositions, where there is no layout, the two labellings are compared). The task
        returned is then a copy bound to ``world``: its ``world`` is the world planned on,
        and every cell's letter is read from that world. The copy is remembered (weakly,
        while it is in use: ``result.task`` of a plan holds it), so planning it many times
        on the other world reuses one copy.

        Args:
            world: the world to plan in.

        Returns:
            ``self`` for its own world, else the copy bound to ``world``.

        Raises:
            InvalidArgumentError: ``world`` is not a World, or the task was built for a
                world with other letters.
        """
        if world is self.world:
            return self
        if not isinstance(world, World):
            raise InvalidArgumentError(
                f"world is {type(world).__name__} {format_value(world)}, expected an apmdp World"
            )
        bound = self._bound.get(id(world))
        if bound is not None and bound.world is world:
            return bound
        if not self._fits(world):
            raise InvalidArgumentError(
                f"the task {format_value(self.text)} was built for the world "
                f"{format_value(self.world.name)}, whose cells have other letters than those "
                f"of {format_value(world.name)}: build it for this world with "
                "apmdp.task(world, ...)"
            )
        bound = replace(self, world=world)
        self._bound[id(world)] = bound
        return bound

    def _fits(self, world: World) -> bool:
        """Whether ``world``'s cells have the letters of this task's world (see for_world)."""
        props = self.propositions
        if not all(p in world.propositions for p in props):
            return False
        mine, theirs = layout_of(self.world, props), layout_of(world, props)
        if mine is not None and theirs is not None:
            return (
                theirs.letters == self.letters
                and np.array_equal(theirs.room_letter, mine.room_letter)
                and np.array_equal(theirs.cells, mine.cells)
                and np.array_equal(theirs.cell_letters, mine.cell_letters)
            )
        letters, letter_of_cell = world.letters(props)
        return tuple(letters) == self.letters and np.array_equal(
            letter_of_cell, self.letter_of_cell
        )

    def started_at(self, state: int) -> Task:
        """The task whose plans start in ``state`` after their start cell is read.

        A fresh initial state is added whose every letter leads to ``state``: a plan from
        any start cell then begins in ``state``, and the rest of the automaton (its states,
        accepting and rejecting) is unchanged.

        Args:
            state: a state of this task (see :meth:`check_state`).

        Returns:
            The task with ``q0`` the added state.

        Raises:
            InvalidArgumentError: ``state`` is not a state of this task.
        """
        state = self.check_state(state, "state")
        row = np.full((1, self.delta.shape[1]), state, dtype=np.int32)
        delta = np.vstack([self.delta, row])
        delta.flags.writeable = False
        return replace(self, delta=delta, q0=self.n_states)


def _is_index(value: object) -> bool:
    """Whether ``value`` is an int (Python or numpy), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


#: What :func:`build_task` (and :func:`apmdp.plan`) accept as a task.
TaskSpec = str | Formula | PlanningAutomaton | Task


def check_world(world: object) -> World:
    """``world`` itself, or an :class:`InvalidArgumentError` saying what it is instead."""
    if isinstance(world, World):
        return world
    hint = ""
    if isinstance(world, str):
        hint = f" (a world named on the command line is apmdp.worlds.get({format_value(world)}))"
    kind = "None" if world is None else f"a {type(world).__name__} {format_value(world)}"
    raise InvalidArgumentError(f"world is {kind}, expected an apmdp World{hint}")


def build_task(
    world: World,
    task: TaskSpec,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> Task:
    """Build a task for ``world`` once, to plan it many times (``apmdp.task``).

    An automaton built over another alphabet (for instance every subset of its
    propositions) is re-indexed onto the world's letters. A :class:`Task` is returned as it
    is for its own world, and bound to another world whose letters fit
    (:meth:`Task.for_world`).

    Args:
        world: the world to plan in.
        task: LTL text, a :class:`~apmdp.ltl.Formula`, a planning automaton or a Task.
        max_states: the translation's state budget (see :func:`apmdp.ltl.to_automaton`).
        time_limit: the translation's time budget in seconds (parsing included), or None.

    Returns:
        The :class:`Task`.

    Raises:
        ParseError: if the text does not parse.
        UnknownPropositionError: if the task names propositions the world lacks.
        InvalidArgumentError: if ``world`` is not a World, ``task`` is none of the accepted
            kinds (or a Task for a world with other letters), or a budget is malformed.
        AutomatonTooLargeError: past ``max_states`` or ``time_limit``
            (:class:`~apmdp.errors.AutomatonTimeLimitError`).
    """
    world = check_world(world)
    if isinstance(task, Task):
        return task.for_world(world)
    check_max_states(max_states)
    deadline = Deadline.after(time_limit)
    with running(deadline):
        return _build(world, task, max_states, deadline)


def _letters(world: World, props: list[str]) -> list[frozenset[str]]:
    """The world's letters over ``props``, numbered as ``world.letters`` numbers them.

    Read from the world's letter layout where it has one: no world-sized array.
    """
    layout = layout_of(world, tuple(props))
    if layout is None:
        return world.letters(props)[0]
    return list(layout.letters)


def _build(world: World, task: object, max_states: int, deadline: Deadline | None) -> Task:
    if isinstance(task, str):
        task = parse(task)
    formula: Formula | None
    if isinstance(task, Formula):
        formula = task
        props = sorted(formula.propositions)
        letters = _letters(world, props)  # UnknownPropositionError first
        remaining = None if deadline is None else max(0.0, deadline.remaining())
        automaton = to_automaton(formula, letters, max_states=max_states, time_limit=remaining)
        delta = np.asarray(automaton.delta)
    elif isinstance(task, PlanningAutomaton):
        automaton = task
        formula = automaton.formula
        props = sorted(automaton.propositions)
        letters = _letters(world, props)  # UnknownPropositionError first
        columns = [automaton.letter_id(letter) for letter in letters]
        delta = np.asarray(automaton.delta)[:, columns]
    else:
        raise InvalidArgumentError(
            f"a task is LTL text, a Formula, a PlanningAutomaton or a Task, got "
            f"{type(task).__name__} {format_value(task)}"
        )
    delta = np.ascontiguousarray(delta, dtype=np.int32)
    delta.flags.writeable = False
    return Task(
        formula=formula,
        automaton=automaton,
        world=world,
        propositions=tuple(props),
        letters=tuple(letters),
        delta=delta,
        q0=int(automaton.initial),
        accepting=int(automaton.accepting),
        rejecting=None if automaton.rejecting is None else int(automaton.rejecting),
    )
