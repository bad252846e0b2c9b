"""Planning automata: the deterministic automata both planners consume.

A :class:`PlanningAutomaton` reads the letters of an alphabet (letter id = index) and has
one accepting absorbing state (task done) and at most one rejecting absorbing state (task
failed). It moves to the accepting state at the first position whose letter makes the
rest of the task hold if the robot stays there (DESIGN.md, "Semantics"). Beside the
planning table it keeps the exact stutter monitor, so :meth:`PlanningAutomaton.accepts`
decides any finite trace exactly, also one that goes on after the task was done.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from apmdp.errors import (
    AlphabetError,
    AutomatonTimeLimitError,
    InvalidArgumentError,
    UnsupportedTaskError,
)
from apmdp.ltl.alphabet import Alphabet, normalise_alphabet
from apmdp.ltl.boolmin import minimal_dnf
from apmdp.ltl.budget import DEFAULT_TIME_LIMIT, Deadline, active_deadline, running
from apmdp.ltl.dfa import (
    can_reach,
    can_reach_rows,
    is_small,
    minimise,
    minimise_rows,
    renumber,
    renumber_rows,
    row_labels,
)
from apmdp.ltl.formula import Formula, describe
from apmdp.ltl.translate import Dnf, Monitor, translate

__all__ = [
    "DEFAULT_MAX_STATES",
    "DEFAULT_TIME_LIMIT",
    "Guard",
    "PlanningAutomaton",
    "to_automaton",
]

#: Default limit on the number of residual states of a translation.
DEFAULT_MAX_STATES = 10_000

BACKENDS = ("apmdp", "spot")


@dataclass(frozen=True)
class Guard:
    """A set of letters labelling a transition, and its minimal boolean formula.

    Attributes:
        letters: the letter ids (indices into the automaton's ``letters``).
        formula: a minimum sum of products over the automaton's propositions that is
            true on these letters and false on the alphabet's others.
    """

    letters: frozenset[int]
    formula: Formula

    def __str__(self) -> str:
        return str(self.formula)


def _quotient(delta: npt.NDArray[np.int64], cls: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    k = int(cls.max()) + 1
    rep = np.empty(k, dtype=np.int64)
    rep[cls[::-1]] = np.arange(len(cls) - 1, -1, -1)
    return cls[delta[rep]]


def _minimal_monitor(monitor: Monitor) -> Monitor:
    """Minimise a monitor (states equal when their stay bits agree on every future)."""
    if is_small(*monitor.delta.shape):
        return _minimal_monitor_rows(monitor)
    labels = row_labels(monitor.stay)
    cls = minimise(monitor.delta, labels)
    qdelta = _quotient(monitor.delta, cls)
    k = qdelta.shape[0]
    qstay = np.zeros((k, monitor.stay.shape[1]), dtype=bool)
    qstay[cls] = monitor.stay
    order, new_id = renumber(qdelta, int(cls[monitor.initial]))
    states = None
    if monitor.states is not None:
        first: dict[int, Dnf] = {}
        for q, c in enumerate(cls.tolist()):
            first.setdefault(c, monitor.states[q])
        states = tuple(first[int(c)] for c in order)
    return Monitor(new_id[qdelta[order]], qstay[order], 0, states)


def _quotient_rows(rows: list[list[int]], cls: list[int]) -> tuple[list[list[int]], list[int]]:
    """The quotient table (rows over classes) and the first state of every class."""
    rep: dict[int, int] = {}
    for q, c in enumerate(cls):
        rep.setdefault(c, q)
    first = [rep[c] for c in range(len(rep))]
    return [[cls[x] for x in rows[q]] for q in first], first


def _minimal_monitor_rows(monitor: Monitor) -> Monitor:
    """:func:`_minimal_monitor` with lists (the same result, for small monitors)."""
    rows, stay = monitor.delta.tolist(), monitor.stay.tolist()
    cls = minimise_rows(rows, [tuple(s) for s in stay])
    qrows, first = _quotient_rows(rows, cls)
    order, new_id = renumber_rows(qrows, cls[monitor.initial])
    delta = np.array([[new_id[x] for x in qrows[c]] for c in order], dtype=np.int64)
    stays = np.array([stay[first[c]] for c in order], dtype=bool)
    res = monitor.states
    states = None if res is None else tuple(res[first[c]] for c in order)
    return Monitor(delta.reshape(len(order), -1), stays.reshape(len(order), -1), 0, states)


_Table = tuple[npt.NDArray[np.int64], int, int, int | None]


def _planning_table(monitor: Monitor) -> _Table:
    """The planning automaton of a minimal monitor: (delta, initial, accepting, rejecting)."""
    m, cols = monitor.delta.shape
    if is_small(m + 1, cols):
        return _planning_table_rows(monitor)
    acc = m
    dp = np.where(monitor.stay, acc, monitor.delta)
    dp = np.vstack([dp, np.full((1, cols), acc, dtype=np.int64)])
    labels = np.zeros(m + 1, dtype=np.int64)
    labels[acc] = 1
    cls = minimise(dp, labels)
    qdelta = _quotient(dp, cls)
    order, new_id = renumber(qdelta, int(cls[monitor.initial]), keep=(int(cls[acc]),))
    delta = new_id[qdelta[order]]
    accepting = int(new_id[cls[acc]])
    alive = can_reach(delta, np.arange(len(order)) == accepting)
    dead = np.flatnonzero(~alive)
    assert dead.size <= 1, "minimisation leaves at most one dead state"
    rejecting = int(dead[0]) if dead.size else None
    return delta, 0, accepting, rejecting


def _planning_table_rows(monitor: Monitor) -> _Table:
    """:func:`_planning_table` with lists (the same result, for small monitors)."""
    m, cols = monitor.delta.shape
    acc = m
    rows = [
        [acc if s else q for q, s in zip(drow, srow, strict=True)]
        for drow, srow in zip(monitor.delta.tolist(), monitor.stay.tolist(), strict=True)
    ]
    rows.append([acc] * cols)
    cls = minimise_rows(rows, [False] * m + [True])
    qrows, _ = _quotient_rows(rows, cls)
    order, new_id = renumber_rows(qrows, cls[monitor.initial], keep=(cls[acc],))
    table = [[new_id[x] for x in qrows[c]] for c in order]
    accepting = new_id[cls[acc]]
    alive = can_reach_rows(table, [q == accepting for q in range(len(order))])
    dead = [q for q, ok in enumerate(alive) if not ok]
    assert len(dead) <= 1, "minimisation leaves at most one dead state"
    delta = np.array(table, dtype=np.int64).reshape(len(order), cols)
    return delta, 0, accepting, dead[0] if dead else None


class PlanningAutomaton:
    """A deterministic planning automaton over an alphabet of letters (immutable).

    Attributes:
        propositions: the sorted proposition names the automaton reads.
        letters: the alphabet; letter id = index. Letters may hold other names (ignored).
        n_states: number of states.
        initial: the state before any letter is read (the product starts at
            ``(s0, delta[initial, L(s0)])``).
        accepting: the accepting absorbing state (task done).
        rejecting: the rejecting absorbing state (task failed), or None if the task can
            always still be done.
        delta: ``int32[n_states, n_letters]``, ``q' = delta[q, letter_id]`` (read-only).
        formula: the task formula, or None for an automaton read from HOA.
    """

    __slots__ = (
        "_alphabet",
        "_guards",
        "_minimal",
        "_raw",
        "_unsupported",
        "accepting",
        "delta",
        "formula",
        "initial",
        "letters",
        "n_states",
        "propositions",
        "rejecting",
    )

    propositions: tuple[str, ...]
    letters: tuple[frozenset[str], ...]
    n_states: int
    initial: int
    accepting: int
    rejecting: int | None
    delta: npt.NDArray[np.int32]
    formula: Formula | None
    _alphabet: Alphabet
    _raw: Monitor
    _minimal: Monitor | None
    _guards: dict[frozenset[int], Guard]
    _unsupported: str | None

    def __init__(
        self,
        monitor: Monitor,
        alphabet: Alphabet,
        *,
        formula: Formula | None = None,
        unsupported: str | None = None,
    ) -> None:
        """Build from an exact stutter monitor whose columns are ``alphabet.projections``.

        Prefer :func:`to_automaton` or :func:`apmdp.ltl.from_hoa`.
        """
        # The minimal planning table is canonical (breadth-first numbering of the minimal
        # automaton), so it comes from the monitor as given; the minimal monitor, which
        # only the exact stutter test needs, is built on first use (``_monitor``).
        pdelta, initial, accepting, rejecting = _planning_table(monitor)
        delta = np.ascontiguousarray(pdelta[:, alphabet.proj_of], dtype=np.int32)
        delta.setflags(write=False)
        setter = object.__setattr__
        setter(self, "_alphabet", alphabet)
        setter(self, "_raw", monitor)
        setter(self, "_minimal", None)
        setter(self, "_guards", {})
        setter(self, "_unsupported", unsupported)
        setter(self, "propositions", alphabet.propositions)
        setter(self, "letters", alphabet.letters)
        setter(self, "n_states", int(delta.shape[0]))
        setter(self, "initial", initial)
        setter(self, "accepting", accepting)
        setter(self, "rejecting", rejecting)
        setter(self, "delta", delta)
        setter(self, "formula", formula)

    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError("PlanningAutomaton is immutable")

    @property
    def _monitor(self) -> Monitor:
        """The minimal exact stutter monitor (built on first use)."""
        mon = self._minimal
        if mon is None:
            mon = _minimal_monitor(self._raw)
            for arr in (mon.delta, mon.stay):
                arr.setflags(write=False)
            object.__setattr__(self, "_minimal", mon)
            object.__setattr__(self, "_raw", mon)  # the raw monitor is no longer needed
        return mon

    def __repr__(self) -> str:
        what = f"formula={str(self.formula)!r}" if self.formula is not None else "from HOA"
        return (
            f"PlanningAutomaton({what}, n_states={self.n_states}, "
            f"n_letters={len(self.letters)}, accepting={self.accepting}, "
            f"rejecting={self.rejecting})"
        )

    # ---------------------------------------------------------------- reading letters

    @property
    def n_letters(self) -> int:
        """Number of letters of the alphabet."""
        return len(self.letters)

    def letter_id(self, letter: Iterable[str]) -> int:
        """The id of ``letter`` (a set of true names; names outside the automaton ignored).

        Raises:
            AlphabetError: if no letter of the alphabet has the same projection.
        """
        return self._alphabet.letter_id(letter)

    def _check_state(self, q: int) -> int:
        if isinstance(q, bool) or not isinstance(q, int | np.integer):
            raise AlphabetError(f"automaton state must be an int, got {q!r}")
        if not 0 <= q < self.n_states:
            raise AlphabetError(f"automaton state {q} is not in 0..{self.n_states - 1}")
        return int(q)

    def step(self, q: int, letter: Iterable[str]) -> int:
        """The planning successor of state ``q`` on ``letter`` (a set of true names)."""
        return int(self.delta[self._check_state(q), self.letter_id(letter)])

    def run(self, trace: Sequence[Iterable[str]]) -> list[int]:
        """The planning states after each letter of ``trace`` (from ``initial``)."""
        q = self.initial
        out = []
        for letter in trace:
            q = int(self.delta[q, self.letter_id(letter)])
            out.append(q)
        return out

    def completes(self, trace: Sequence[Iterable[str]]) -> bool:
        """Whether the planning run reaches the accepting state (the task got done)."""
        states = self.run(trace)
        return bool(states) and states[-1] == self.accepting

    def accepts(self, trace: Sequence[Iterable[str]]) -> bool:
        """Whether a finite trace satisfies the task under the stutter semantics.

        ``a_0 .. a_n`` is accepted iff the infinite word ``a_0 .. a_n a_n a_n ...`` is a
        model (exact, also for traces that go on after the task was done).

        Raises:
            AlphabetError: on an empty trace or a letter outside the alphabet.
        """
        ids = [self.letter_id(x) for x in trace]
        if not ids:
            raise AlphabetError("an empty trace has no last letter to stay on")
        mon = self._monitor
        cols = self._alphabet.proj_of
        q = mon.initial
        for lid in ids[:-1]:
            q = int(mon.delta[q, cols[lid]])
        return bool(mon.stay[q, cols[ids[-1]]])

    # ------------------------------------------------------------------------ guards

    def _guard(self, letter_ids: npt.NDArray[np.intp]) -> Guard:
        key = frozenset(int(x) for x in letter_ids)
        g = self._guards.get(key)
        if g is None:
            projs = self._alphabet.projections
            cols = self._alphabet.proj_of
            on = {projs[cols[i]] for i in key}
            off = {projs[cols[i]] for i in range(self.n_letters) if i not in key}
            g = Guard(key, minimal_dnf(self.propositions, on, off))
            self._guards[key] = g
        return g

    def guard(self, q: int, q2: int) -> Guard:
        """The letters taking ``q`` to ``q2`` (possibly none), with a minimal formula."""
        q, q2 = self._check_state(q), self._check_state(q2)
        return self._guard(np.flatnonzero(self.delta[q] == q2))

    def self_loop(self, q: int) -> Guard | None:
        """The guard of the self-loop on ``q``, or None if every letter leaves ``q``."""
        ids = np.flatnonzero(self.delta[self._check_state(q)] == q)
        return self._guard(ids) if ids.size else None

    def edges(self) -> list[tuple[int, int, Guard]]:
        """Every transition between distinct states, as ``(q, q2, guard)``, sorted."""
        out = []
        for q in range(self.n_states):
            for q2 in np.unique(self.delta[q]).tolist():
                if q2 != q:
                    out.append((q, int(q2), self.guard(q, q2)))
        return out

    # -------------------------------------------------------------------- refusals

    @property
    def unsupported_reason(self) -> str | None:
        """Why the planners refuse this task (a recurrence), or None."""
        if self._unsupported is not None:
            return self._unsupported
        if self.formula is not None:
            from apmdp.ltl.recurrence import recurrence_reason

            return recurrence_reason(self.formula)
        return None

    def require_supported(self) -> None:
        """Raise UnsupportedTaskError (with the reason) for recurrence tasks."""
        reason = self.unsupported_reason
        if reason is not None:
            raise UnsupportedTaskError(reason)

    # ----------------------------------------------------------------------- output

    def to_hoa(self, *, name: str | None = None) -> str:
        """HOA v1 text of the planning automaton (see :mod:`apmdp.ltl.hoa`)."""
        from apmdp.ltl.hoa import to_hoa

        return to_hoa(self, name=name)

    def to_dot(self) -> str:
        """Graphviz DOT text (see :mod:`apmdp.ltl.dot`)."""
        from apmdp.ltl.dot import to_dot

        return to_dot(self)

    def same_language(self, other: PlanningAutomaton, *, semantics: str = "stutter") -> bool:
        """Whether two automata over the same letters accept the same finite traces.

        Args:
            other: an automaton with the same alphabet (same letters, same order).
            semantics: ``"stutter"`` (exact: :meth:`accepts`) or ``"planning"``
                (:meth:`completes`).
        """
        from apmdp.ltl.equivalence import same_language

        return same_language(self, other, semantics=semantics)


def to_automaton(
    formula: Formula | str,
    alphabet: Sequence[Iterable[str]] | None = None,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
    backend: str = "apmdp",
) -> PlanningAutomaton:
    """Translate a task into its planning automaton.

    Args:
        formula: the task (a Formula or LTL text).
        alphabet: the letters (sets of true names; a world's distinct cell labels).
            Default: every subset of the formula's propositions.
        max_states: limit on the translation's residual states.
        time_limit: seconds the translation and minimisation may take (``None``: no
            limit); checked inside every long loop, so the call ends within a fraction of
            a second after it. An earlier deadline of the caller (see
            :func:`apmdp.ltl.budget.running`) applies too. Spot's own translation
            (``backend="spot"``) cannot be interrupted; the limit applies around it.
        backend: ``"apmdp"`` (formula progression, the default) or ``"spot"`` (Spot's
            Python bindings through HOA, if importable).

    Returns:
        The minimal planning automaton.

    Raises:
        ParseError: if ``formula`` is text that does not parse.
        AlphabetError: on a malformed alphabet.
        AutomatonTooLargeError: past ``max_states`` (``limit="max_states"``) or when a
            residual is too large (``limit="dnf_terms"``).
        AutomatonTimeLimitError: past ``time_limit`` (an AutomatonTooLargeError with
            ``limit="time_limit"``).
        InvalidArgumentError: on an unknown backend or a bad ``max_states``/``time_limit``.
        MissingDependencyError: for ``backend="spot"`` without Spot's Python bindings.
    """
    from apmdp.ltl.parser import parse

    deadline = Deadline.after(time_limit)  # first, so that parsing counts too
    f = parse(formula) if isinstance(formula, str) else formula
    if not isinstance(f, Formula):
        raise InvalidArgumentError(f"to_automaton needs a Formula or LTL text, got {formula!r}")
    check_max_states(max_states)
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"unknown backend {backend!r}; choose one of {list(BACKENDS)}")
    alpha = normalise_alphabet(alphabet, f.propositions)
    with running(deadline):
        active = active_deadline()
        try:
            if backend == "spot":
                from apmdp.ltl.spot_backend import spot_automaton

                return spot_automaton(f, alpha, max_states=max_states)
            monitor = translate(f, alpha.projections, max_states=max_states)
            return PlanningAutomaton(monitor, alpha, formula=f)
        except AutomatonTimeLimitError:
            if active is None:  # pragma: no cover - only an active deadline raises it
                raise
            raise active.error(f"translating {describe(f)}") from None


def check_max_states(max_states: object) -> int:
    """Validate a state budget: a positive int.

    Raises:
        InvalidArgumentError: naming the value.
    """
    if isinstance(max_states, bool) or not isinstance(max_states, int) or max_states < 1:
        raise InvalidArgumentError(f"max_states must be a positive int, got {max_states!r}")
    return max_states
