"""One place where the planners call the Rust core: settings, counting, plan extraction.

Every solve of every method goes through :class:`Solver`, so that all methods in a
comparison run with identical settings and every backup is counted once.

AP-MDP runs many small solves per task (a room's local model, a block graph), where the
checks and conversions of :func:`apmdp.solve.solve` cost more than the value iteration
itself. :class:`Solver` therefore calls the core's ``reach``: the core's solve with the
planners' options (``Options::planner`` in the core, the same defaults as
:func:`apmdp.solve.solve`, lexicographic ``steps`` included; ``tests/test_plan_lean.py``
checks that they agree), the paper's rewards computed in the core from the masks, and only
the start's value and probability, the counts and the plan back (the full-size policy only
when asked for). A chain of hops (a room plan's refinement) is one call:
:meth:`Solver.reach_chain`.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from time import perf_counter
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from apmdp import _core
from apmdp.errors import InvalidArgumentError
from apmdp.mdp import MDP
from apmdp.plan.result import PlanStats
from apmdp.solve import _integer, _show

__all__ = ["OBJECTIVES", "Chain", "Hop", "Reach", "Solver", "SolverSettings", "add_counts"]

#: Objective names accepted by the planners (the core's ``ObjectiveKind::PLANNER``, a
#: subset of :class:`apmdp.solve.Objective`).
OBJECTIVES: tuple[str, ...] = _core.PLANNER_OBJECTIVES


@dataclass(frozen=True)
class SolverSettings:
    """Settings shared by every solve of a planning call.

    Attributes:
        objective: ``"steps"`` (minimum expected number of actions) or ``"paper"`` (the
            reference's discounted reward: +100 goal, -1 stay, -100 failure, gamma 0.99,
            Gauss-Seidel from 0, tolerance 1e-4, at most 50 sweeps).
        max_plan_steps: step cap of a plan extracted from a policy (the reference: 100);
            ``None`` means the number of states of the solved MDP (a plan never needs
            more: a longer walk only repeats a cycle, so larger caps act as that).

    Raises:
        InvalidArgumentError: an unknown objective, or a cap that is not an integer >= 1.
    """

    objective: str = "steps"
    max_plan_steps: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.objective, str) or self.objective not in OBJECTIVES:
            names = ", ".join(repr(o) for o in OBJECTIVES)
            raise InvalidArgumentError(
                f"objective is {_show(self.objective)}, expected one of {names}"
            )
        if self.max_plan_steps is not None:
            _integer("max_plan_steps", self.max_plan_steps, minimum=1)


class Reach(NamedTuple):
    """A plan inside one solved MDP (a named tuple: AP-MDP builds thousands per second).

    Attributes:
        states: the visited states of that MDP, the start first.
        actions: the action taken at each step (index among the state's rows).
        expected: the start state's value (expected steps for ``steps``; ``inf`` when the
            target is reached with probability below 1).
        probability: the start state's maximal probability of reaching the target
            (``steps``: the policy attains it, and among the policies that do it minimises
            the expected steps until the run ends); 1.0 for ``paper``, which does not
            compute it.
    """

    states: list[int]
    actions: list[int]
    expected: float
    probability: float = 1.0


class Hop(NamedTuple):
    """One hop of a chain (see :meth:`Solver.reach_chain`).

    Attributes:
        mdp: the hop's model (e.g. a room's local model).
        goal: bool mask of goal states of ``mdp``.
        avoid: bool mask of avoid states of ``mdp``.
        cells: int64, the world cell of every state of ``mdp``.
    """

    mdp: MDP
    goal: NDArray[np.bool_]
    avoid: NDArray[np.bool_]
    cells: NDArray[np.int64]


class Chain(NamedTuple):
    """The result of :meth:`Solver.reach_chain`.

    Attributes:
        cells: world cells visited, the start first, every solved hop after it.
        actions: the action of each step (index among the local state's rows).
        ends: per solved hop, the index in ``cells`` where it ended: hop ``i`` is
            ``cells[a:ends[i] + 1]`` and ``actions[a:ends[i]]`` with ``a = ends[i - 1]``
            (0 for the first hop).
        failed: the first hop without a plan (the chain stopped there), else ``None``.
        stopped: the first hop whose start cell was in its ``stop_at`` cells (not solved,
            nothing counted), else ``None``.
    """

    cells: list[int]
    actions: list[int]
    ends: list[int]
    failed: int | None
    stopped: int | None


def _mask(a: np.ndarray) -> np.ndarray:
    """``a`` as a contiguous bool array (no copy when it is one)."""
    if a.dtype != np.bool_ or not a.flags.c_contiguous:
        return np.ascontiguousarray(a, dtype=np.bool_)
    return a


def _ids(a: np.ndarray) -> np.ndarray:
    """``a`` as a contiguous int64 array (no copy when it is one)."""
    if a.dtype != np.int64 or not a.flags.c_contiguous:
        return np.ascontiguousarray(a, dtype=np.int64)
    return a


_NO_POLICY: np.ndarray = np.zeros(0, dtype=np.int32)


class Solver:
    """Runs solves with fixed settings and adds their counts to a :class:`PlanStats`.

    Args:
        settings: the solver settings.
        stats: where sweeps, backups and times are added.
    """

    def __init__(self, settings: SolverSettings, stats: PlanStats) -> None:
        self.settings = settings
        self.stats = stats
        self._objective = str(settings.objective)
        # A plan never takes more steps than the model has states (the core caps it
        # there): any larger cap acts as that, so it is clamped to the core's range.
        cap = settings.max_plan_steps
        self._cap = None if cap is None else min(int(cap), sys.maxsize)
        #: The policy of the latest solve with ``policy=True`` (one action index per state,
        #: -1 where none); empty after a solve without it.
        self.last_policy: np.ndarray = _NO_POLICY
        #: The start state's value in the latest solve (``inf`` with ``steps``: the target
        #: is not reached with probability 1).
        self.last_start_value: float = float("inf")
        #: The start state's maximal probability of reaching the target in the latest
        #: :meth:`reach` (``steps``; ``nan`` for ``paper``, 0.0 for an empty target).
        self.last_start_probability: float = 0.0

    def reach(
        self,
        mdp: MDP,
        target: np.ndarray,
        avoid: np.ndarray,
        start: int,
        *,
        nonempty: bool = False,
        policy: bool = False,
    ) -> Reach | None:
        """Solve "reach ``target`` from ``start`` without entering ``avoid``" and extract.

        Args:
            mdp: an :class:`apmdp.MDP`.
            target: bool mask of goal states (absorbing), one per state of ``mdp``.
            avoid: bool mask of failure states (absorbing), one per state of ``mdp``.
            start: the start state (solve restricted to what it reaches).
            nonempty: the caller knows ``target`` holds a state (skips the check).
            policy: keep the solve's policy in :attr:`last_policy` (otherwise it is not
                converted back from the core, and :attr:`last_policy` is empty).

        Returns:
            The plan, or ``None`` if the policy from ``start`` does not reach the target.
            With ``steps`` a plan is returned whenever the target is reachable at all
            (``probability > 0``; below 1 when a slip can end the run first: callers that
            need certainty read :attr:`Reach.probability`); with ``paper``, when the capped
            value iteration found one within the plan's step cap.
        """
        if not nonempty and not target.any():
            self.last_start_value = float("inf")
            self.last_start_probability = 0.0
            return None  # nothing to reach: no solve needed
        # The hot path of AP-MDP (thousands of tiny solves per task): no helper calls here.
        if target.dtype != np.bool_ or not target.flags.c_contiguous:
            target = np.ascontiguousarray(target, dtype=np.bool_)
        if avoid.dtype != np.bool_ or not avoid.flags.c_contiguous:
            avoid = np.ascontiguousarray(avoid, dtype=np.bool_)
        t0 = perf_counter()
        r = _core.reach(mdp._core, target, avoid, start, self._objective, self._cap, policy)
        stats = self.stats
        seconds = stats.seconds
        seconds["solve"] = seconds.get("solve", 0.0) + (perf_counter() - t0)
        stats.solves += 1
        stats.sweeps += r.sweeps
        stats.backups += r.backups
        stats.backups_paper += r.backups_paper
        sizes = stats.sizes
        sizes["considered_states"] = sizes.get("considered_states", 0) + r.n_considered
        if not r.converged:
            stats.converged = False
        self.last_policy = r.policy if policy and r.policy is not None else _NO_POLICY
        value = self.last_start_value = r.value
        probability = self.last_start_probability = r.probability
        # The extracted execution stops at target *or* avoid states; only a target counts
        # (with the paper's rewards a trapped greedy policy walks into an avoid state).
        states = r.states
        if not r.reached or not target[states[-1]]:
            return None
        # ``paper`` computes no probability (NaN): its plans count as 1.0.
        return Reach(states, r.actions, value, probability if probability >= 0.0 else 1.0)

    def reach_chain(
        self,
        hops: Sequence[Hop],
        start: int,
        *,
        stop_at: Sequence[NDArray[np.int64] | None] | None = None,
    ) -> Chain:
        """Solve a chain of hops in one call into the core.

        Hop 0 starts at world cell ``start``; hop ``i + 1`` starts at the world cell where
        hop ``i`` ended (its local state is found in hop ``i + 1``'s ``cells``). Each hop
        is what :meth:`reach` on ``(hop.mdp, hop.goal, hop.avoid, local start)`` gives, and
        the stats are counted as that sequence of :meth:`reach` calls counts them (an empty
        goal fails its hop without a solve); a failed hop ends the chain.

        Args:
            hops: the hops, in order.
            start: the world cell where the chain starts.
            stop_at: optional, per hop, world cells at which the hop must not be solved
                (e.g. starts whose answer the caller has memoised): the chain then ends
                with ``stopped`` set to that hop.

        Returns:
            The concatenated plan, the end of each solved hop, and which hop failed or
            stopped the chain.

        Raises:
            InvalidArgumentError: a hop's arrays do not match its model, a hop's start cell
                is not in its ``cells`` (the message names the hop and the cell), or
                ``stop_at`` has not one entry per hop.
        """
        raw_hops = [(h.mdp._core, _mask(h.goal), _mask(h.avoid), _ids(h.cells)) for h in hops]
        stops = None if stop_at is None else [None if a is None else _ids(a) for a in stop_at]
        t0 = perf_counter()
        c = _core.reach_chain(
            raw_hops, int(start), self._objective, stop_at=stops, max_plan_steps=self._cap
        )
        self._count(
            perf_counter() - t0, c.solves, c.sweeps, c.backups, c.backups_paper, c.n_considered
        )
        if not c.converged:
            self.stats.converged = False
        self.last_policy = _NO_POLICY
        if c.solves:
            self.last_start_value = c.last_value
        return Chain(c.cells, c.actions, c.ends, c.failed, c.stopped)

    def _count(
        self, seconds: float, solves: int, sweeps: int, backups: int, paper: int, considered: int
    ) -> None:
        """Adds one core call's counts to the stats."""
        add_counts(self.stats, seconds, solves, sweeps, backups, paper, considered)


def add_counts(
    stats: PlanStats,
    seconds: float,
    solves: int,
    sweeps: int,
    backups: int,
    paper: int,
    considered: int,
    *,
    converged: bool = True,
) -> None:
    """Adds one core call's counts (and its time, under ``"solve"``) to ``stats``.

    Every planner solve made outside :meth:`Solver.reach` (a chain, a whole-model solve of
    the slippery planner) is counted here, as :meth:`Solver.reach` counts its own.
    """
    times = stats.seconds
    times["solve"] = times.get("solve", 0.0) + seconds
    stats.solves += solves
    stats.sweeps += sweeps
    stats.backups += backups
    stats.backups_paper += paper
    sizes = stats.sizes
    sizes["considered_states"] = sizes.get("considered_states", 0) + considered
    if not converged:
        stats.converged = False
