"""What a planner returns: the status, the plan (cells, actions, automaton states), stats."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from apmdp.errors import InvalidArgumentError

if TYPE_CHECKING:
    from apmdp.plan.check import CheckReport
    from apmdp.plan.task import Task

__all__ = ["Optimum", "PathOutcome", "PathStatus", "PlanResult", "PlanStats", "PlanStatus", "gap"]

Cell = tuple[int, int, int]


class PlanStatus(StrEnum):
    """Outcome of a planning call (a ``str`` enum: ``PlanStatus.SOLVED == "solved"``)."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    UNSUPPORTED = "unsupported"
    BUDGET = "budget"


class PathStatus(StrEnum):
    """What became of one automaton path AP-MDP tried (a ``str`` enum)."""

    SOLVED = "solved"
    REPAIRED = "solved after hand-off repair"
    FAILED = "failed"


@dataclass
class PathOutcome:
    """One automaton path AP-MDP tried, and what became of it.

    Attributes:
        states: the automaton states along the path, initial to accepting.
        levels: the abstraction level each edge's sub-problem was solved at (up to the
            edge that failed).
        outcome: solved, solved after a hand-off repair (the greedy concatenation stopped
            at a later edge; it was re-run with each goal restricted to the cells from
            which the rest of the path can be completed), or failed.
        length: the concatenated plan's number of actions (``None`` unless solved).
        failed_edge: the index of the edge whose sub-problem had no plan (``None`` unless
            failed).
    """

    states: list[int]
    levels: list[int]
    outcome: PathStatus
    length: int | None = None
    failed_edge: int | None = None

    @property
    def solved(self) -> bool:
        """Whether the path gave a plan (with or without a hand-off repair)."""
        return self.outcome is not PathStatus.FAILED

    def describe(self) -> str:
        """The outcome in words (``"failed at edge 1"``, ``"solved"``, ...)."""
        if self.outcome is PathStatus.FAILED:
            return f"failed at edge {self.failed_edge}"
        return str(self.outcome)


def gap(expected_steps: float | None, optimum: float | None) -> float | None:
    """The relative gap of a policy's expected steps to the optimum's.

    Args:
        expected_steps: the method's policy's exact expected number of steps.
        optimum: P-MDP's (the optimum's) on the same task.

    Returns:
        ``(expected_steps - optimum) / optimum``; ``None`` unless both are finite and the
        optimum is positive (a policy that completes the task with probability below 1
        has no finite expectation; a benchmark's tasks are never satisfied at the start).

    Raises:
        InvalidArgumentError: either value is not a number (a bool among them), NaN or
            negative: no expected number of steps is, so the row is broken (never a
            silently missing gap).

    >>> gap(11.0, 10.0)
    0.1
    >>> gap(float("inf"), 10.0) is None
    True
    """
    if expected_steps is None or optimum is None:
        return None
    e = _expected("expected_steps", expected_steps)
    opt = _expected("optimum", optimum)
    if not (math.isfinite(e) and math.isfinite(opt)) or opt <= 0:
        return None
    return (e - opt) / opt


def _expected(name: str, value: object) -> float:
    """``value`` as an expected number of steps: a number in ``[0, inf]``, else an error."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise InvalidArgumentError(
            f"{name} is {value!r}, expected a number of steps (a float in [0, inf])"
        )
    v = float(value)
    if math.isnan(v) or v < 0:
        raise InvalidArgumentError(f"{name} is {v!r}, expected a number of steps in [0, inf]")
    return v


@dataclass(frozen=True)
class Optimum:
    """P-MDP's answer to the same task, beside the planned one's (``stats.optimum``).

    Recorded when :func:`apmdp.plan` is asked for it (``optimum=True``) or ran P-MDP
    anyway (AP-MDP's safety net on a slippery world). P-MDP is exact: its expected steps
    are the optimum of the objective, and with slip its success probability the highest.

    Attributes:
        expected_steps: P-MDP's expected number of actions (deterministic worlds with
            ``steps``: its plan's length; slippery worlds: its policy's exact value,
            ``None`` when that policy completes the task with probability below 1).
        success_probability: slippery worlds: P-MDP's policy's exact probability of
            completing the task; ``None`` on deterministic worlds.
        status: P-MDP's status (``"solved"``, ``"infeasible"``, ...).
        gap: ``(expected_steps of the result - expected_steps) / expected_steps`` when
            both are finite and the optimum is positive, else ``None``.
        seconds: P-MDP's own time (its planning call and evaluation); ``None`` when it ran
            inside the planning call (the safety net, whose time the call's phases hold).
    """

    expected_steps: float | None
    success_probability: float | None
    status: str
    gap: float | None
    seconds: float | None


@dataclass
class PlanStats:
    """Measurements of one planning call.

    Attributes:
        method: ``"pmdp"``, ``"apmdp"`` or ``"apmdp-level0"``.
        objective: ``"steps"`` or ``"paper"``.
        length: the plan's number of actions (``None`` when there is no plan).
        seconds: wall-clock seconds per phase: ``automaton`` (parse and planning
            automaton), ``build`` (products, abstract MDPs), ``solve`` (value iteration),
            ``extract`` (plans from policies), ``evaluate`` (slippery worlds: the exact
            evaluation of the returned policy; reporting, not planning), ``safety``
            (AP-MDP on a slippery world, when its policy may fail: the exact evaluation of
            P-MDP's policy it is compared with; planning work), ``check`` and ``total``;
            ``apmdp plan`` on an English command puts ``load_model`` and ``translate``
            (the language model's loading and the command's translation) first.
        backups: Bellman updates of single states, summed over every solve.
        backups_paper: the reference's count, sweeps x reachable states, summed likewise.
        solves: number of value iterations run.
        sweeps: sweeps summed over every solve.
        sizes: sizes of what was built: ``automaton_states``, ``letters``,
            ``product_states`` (P-MDP, and AP-MDP's fallback), ``subproblems`` (AP-MDP's
            distinct (q, q', start cell) sub-problems), ``considered_states`` (summed over
            every solve: the states it considered, i.e. reached from its start) and, in
            slippery worlds, ``evaluated_states`` (the product states the returned
            policy's Markov chain reaches from the start); AP-MDP on a slippery world:
            ``abstract_states`` (summed over its edges' semi-MDPs), ``options_built`` (room
            options whose models this call built) and ``options_reused`` (the options
            its semi-MDPs' abstract rooms use, summed over the edges, when the call built
            none: taken from the planning context).
        paths: the automaton paths AP-MDP tried, with their outcome.
        paths_total: number of simple paths enumerated (before the bound).
        paths_truncated: whether the path bound cut the enumeration.
        fallbacks: the completeness fallbacks taken, as readable strings.
        levels_used: count of sub-problems solved at each level (keys are levels as str;
            AP-MDP's semi-MDP edge solves on a slippery world count at level 1, or at
            level 0 when every room was expanded into its cells).
        memo_hits: sub-problems answered from the memo.
        abstract_plans: every abstract plan solved (memo misses only), as
            ``{"level": L, "blocks": [block index, ...]}`` (indices into the world's rooms
            for level 1, floors for level 2), start block first.
        already_satisfied: the start cell alone satisfies the task (an empty plan).
        converged: every solve met its tolerance (``False`` with ``objective="paper"`` when
            the 50-sweep cap stopped one, as in the reference).
        note: a human-readable explanation for non-solved statuses.
        optimum: P-MDP's answer beside this one (:class:`Optimum`), when it was run.
    """

    method: str
    objective: str
    length: int | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    backups: int = 0
    backups_paper: int = 0
    solves: int = 0
    sweeps: int = 0
    sizes: dict[str, int] = field(default_factory=dict)
    paths: list[PathOutcome] = field(default_factory=list)
    paths_total: int = 0
    paths_truncated: bool = False
    fallbacks: list[str] = field(default_factory=list)
    levels_used: dict[str, int] = field(default_factory=dict)
    memo_hits: int = 0
    abstract_plans: list[dict[str, Any]] = field(default_factory=list)
    already_satisfied: bool = False
    converged: bool = True
    note: str = ""
    optimum: Optimum | None = None

    def add_time(self, phase: str, seconds: float) -> None:
        """Add ``seconds`` to the time of ``phase``."""
        self.seconds[phase] = self.seconds.get(phase, 0.0) + seconds

    def add_level(self, level: int) -> None:
        """Count one sub-problem solved at ``level``."""
        key = str(level)
        self.levels_used[key] = self.levels_used.get(key, 0) + 1


@dataclass
class PlanResult:
    """A plan for a task in a world, or the reason there is none.

    Attributes:
        status: solved, infeasible, unsupported or budget.
        cells: the cells visited, from the start cell (``len(actions) + 1`` of them when
            solved; ``[start]`` or empty otherwise).
        actions: the action names, one per move.
        automaton_states: the planning automaton's state after each cell of ``cells``
            (product convention: the state after reading that cell's label).
        task: the :class:`~apmdp.plan.task.Task` planned (its formula, automaton and
            arrays), ``None`` when it could not be built (the automaton passed its budget).
        stats: measurements (see :class:`PlanStats`).
        policy: for stochastic worlds, the policy over (cell, automaton state), as
            ``{automaton_state: int8[n_cells]}``: the action id at each cell index (-1
            where it has none), read-only numpy arrays; ``None`` when the world is
            deterministic. AP-MDP's is defined at every cell of every automaton state the
            start can lead to (a slip can carry the robot off the plan); P-MDP's on the
            product states its solve considered.
        expected_steps: the expected number of actions of the policy from the start: in
            deterministic worlds, for ``objective="steps"``, equal to ``length``; in
            slippery worlds (either objective) the exact value of the returned policy
            (:mod:`apmdp.plan.evaluate`), ``None`` when it completes the task with
            probability below 1 (the expectation is infinite).
        success_probability: in slippery worlds, the exact probability that the returned
            policy completes the task from the start (a product state where the policy has
            no action counts as a failure); exactly 1.0 only when every execution
            completes it. ``None`` in deterministic worlds (the plan is one fixed
            sequence, and the independent check proves it completes the task) and when
            there is no plan.
        check: the :class:`~apmdp.plan.check.CheckReport` of the independent check that
            :func:`apmdp.plan` ran on the plan (always ``ok``: a failed check raises);
            ``None`` when there is no plan or ``check_plan=False``.
        task_text: the task as LTL text (Spot syntax); default: ``task.text``.
    """

    status: PlanStatus
    cells: list[Cell]
    actions: list[str]
    automaton_states: list[int]
    task: Task | None
    stats: PlanStats
    policy: dict[int, NDArray[np.int8]] | None = None
    expected_steps: float | None = None
    success_probability: float | None = None
    check: CheckReport | None = None
    task_text: str = ""

    def __post_init__(self) -> None:
        if not self.task_text and self.task is not None:
            self.task_text = self.task.text

    @property
    def length(self) -> int | None:
        """Number of actions of the plan, ``None`` unless solved."""
        return len(self.actions) if self.status is PlanStatus.SOLVED else None

    @property
    def solved(self) -> bool:
        """Whether a plan was found."""
        return self.status is PlanStatus.SOLVED

    def to_dict(self) -> dict[str, Any]:
        """The result as plain JSON-compatible data (the policy is left out).

        ``task`` is the task's LTL text (:attr:`task_text`). Each of ``stats.paths`` has its
        ``outcome`` in words as the JSON document has always had it (``"solved"``,
        ``"solved after hand-off repair"``, ``"failed at edge i"``; see
        :meth:`PathOutcome.describe`) and ``failed_edge`` beside it.
        """
        stats = asdict(self.stats)
        stats["paths"] = [
            {**row, "outcome": path.describe()}
            for row, path in zip(stats["paths"], self.stats.paths, strict=True)
        ]
        return {
            "status": self.status.value,
            "task": self.task_text,
            "length": self.length,
            "cells": [list(c) for c in self.cells],
            "actions": list(self.actions),
            "automaton_states": list(self.automaton_states),
            "expected_steps": (
                None
                if self.expected_steps is None or not math.isfinite(self.expected_steps)
                else self.expected_steps
            ),
            "success_probability": self.success_probability,
            "stats": stats,
        }

    def to_json(self, *, indent: int | None = None) -> str:
        """The result as JSON text (see :meth:`to_dict`)."""
        return json.dumps(self.to_dict(), indent=indent)
