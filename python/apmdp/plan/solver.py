"""One place where the planners call the Rust core: settings, counting, plan extraction.

Every solve of every method goes through :class:`Solver`, so that all methods in a
comparison run with identical settings and every backup is counted once.

AP-MDP runs many small solves per task (a room's local model, a block graph), where the
checks and conversions of :func:`apmdp.solve.solve` cost more than the value iteration
itself. :class:`Solver` therefore fixes the settings once per planning call, with the same
defaults and constants as :func:`apmdp.solve.solve` (imported from it, so both stay in
step; ``tests/test_plan_lean.py`` checks that they agree), and calls the core's ``reach``:
the solve of ``apmdp.solve`` with those options, taking the paper's rewards as three
numbers (not a full-size array) and returning only the start's value, the counts and the
plan as lists (the full-size policy only when asked for).
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter
from typing import Any, NamedTuple

import numpy as np

from apmdp import _core
from apmdp.errors import InvalidArgumentError
from apmdp.plan.result import PlanStats
from apmdp.solve import (
    DEFAULT_MAX_SWEEPS,
    DEFAULT_TOL,
    PAPER_FAIL_REWARD,
    PAPER_GAMMA,
    PAPER_GOAL_REWARD,
    PAPER_MAX_SWEEPS,
    PAPER_STAY_REWARD,
    PAPER_TOL,
    _integer,
    _show,
)

__all__ = ["OBJECTIVES", "Reach", "Solver", "SolverSettings"]

#: Objective names accepted by the planners.
OBJECTIVES = ("steps", "paper")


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
        expected: the start state's value (expected steps for ``steps``).
    """

    states: list[int]
    actions: list[int]
    expected: float


def _core_options(objective: str) -> tuple[str, dict[str, Any]]:
    """The core's objective name and the fixed keyword arguments of ``objective``.

    These are the values :func:`apmdp.solve.solve` passes for the objective with every
    option left at its default and a start state given.
    """
    if objective == "steps":
        return "min-cost", {"tol": DEFAULT_TOL, "max_sweeps": DEFAULT_MAX_SWEEPS}
    if objective == "paper":
        return "discounted", {
            "gamma": PAPER_GAMMA,
            "tol": PAPER_TOL,
            "max_sweeps": PAPER_MAX_SWEEPS,
            "order": "bfs",
        }
    names = ", ".join(repr(o) for o in OBJECTIVES)
    raise InvalidArgumentError(f"objective is {_show(objective)}, expected one of {names}")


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
        self._objective, self._options = _core_options(settings.objective)
        self._paper = settings.objective == "paper"
        # What _core.reach takes: the keyword arguments above, the paper's rewards.
        self._paper_rewards = (
            (PAPER_GOAL_REWARD, PAPER_STAY_REWARD, PAPER_FAIL_REWARD) if self._paper else None
        )
        self._gamma = float(self._options.get("gamma", PAPER_GAMMA))
        self._tol = float(self._options["tol"])
        self._max_sweeps = int(self._options["max_sweeps"])
        self._cap = settings.max_plan_steps
        #: The policy of the latest solve with ``policy=True`` (one action index per state,
        #: -1 where none); empty after a solve without it.
        self.last_policy: np.ndarray = _NO_POLICY
        #: The start state's value in the latest solve (``inf``: unsolvable with ``steps``).
        self.last_start_value: float = float("inf")

    def reach(
        self,
        mdp: Any,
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
            The plan, or ``None`` if the policy from ``start`` does not reach the target
            (no plan exists, or with ``objective="paper"`` the capped value iteration did
            not find one within the plan's step cap).
        """
        if not nonempty and not target.any():
            self.last_start_value = float("inf")
            return None  # nothing to reach: no solve needed
        if target.dtype != np.bool_ or not target.flags.c_contiguous:
            target = np.ascontiguousarray(target, dtype=np.bool_)
        if avoid.dtype != np.bool_ or not avoid.flags.c_contiguous:
            avoid = np.ascontiguousarray(avoid, dtype=np.bool_)
        # A plan never takes more steps than the MDP has states (the core caps it there
        # too); capping here keeps any integer the caller gave within the core's range.
        n_states = int(mdp.n_states)
        cap = n_states if self._cap is None else min(int(self._cap), n_states)
        cap = max(1, cap)
        t0 = perf_counter()
        raw = _core.reach(
            mdp._core,
            target,
            avoid,
            start,
            paper=self._paper_rewards,
            gamma=self._gamma,
            tol=self._tol,
            max_sweeps=self._max_sweeps,
            max_plan_steps=cap,
            want_policy=policy,
        )
        value, sweeps, backups, backups_paper, converged, n_cons, plan, pol = raw
        stats = self.stats
        seconds = stats.seconds
        seconds["solve"] = seconds.get("solve", 0.0) + (perf_counter() - t0)
        stats.solves += 1
        stats.sweeps += sweeps
        stats.backups += backups
        stats.backups_paper += backups_paper
        sizes = stats.sizes
        sizes["considered_states"] = sizes.get("considered_states", 0) + n_cons
        if not converged:
            stats.converged = False
        self.last_policy = _NO_POLICY if pol is None else pol
        self.last_start_value = value
        # The extracted execution stops at target *or* avoid states; only a target counts
        # (with the paper's rewards a trapped greedy policy walks into an avoid state).
        if plan is None:
            return None
        path, actions, reached = plan
        if not reached or not target[path[-1]]:
            return None
        return Reach(path, actions, value)
