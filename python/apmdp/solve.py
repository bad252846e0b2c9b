"""Value iteration on an :class:`~apmdp.mdp.MDP`: :func:`solve` and :class:`SolveResult`.

Objectives (by name, :class:`Objective`):

* ``steps``: minimum expected total cost (one per action unless the MDP has costs) to reach
  the target. Computed on the states that reach the target with probability 1 (graph
  analysis first); the others get ``inf``. Exact in deterministic worlds. Lexicographic
  where the target is reached with a probability strictly between 0 and 1: those states get
  a policy too, the one that maximises the probability of reaching the target first and then
  minimises the expected cost until the run ends (at a target, an avoid state or a state
  from which the target is unreachable); the result's ``probability`` and
  ``steps_to_end`` give both numbers per state.
* ``reach``: maximum probability of reaching the target.
* ``discounted``: maximum expected discounted reward,
  ``Q(s, a) = reward[row] + sum_s' p(s'|s,a) (arrival_reward[s'] + gamma V(s'))``; target
  and avoid states are terminal (value 0, never updated).
* ``paper``: the paper's settings of ``discounted``: +100 on entering a target, -100 on
  entering an avoid state (both terminal), -1 otherwise; gamma 0.99, Gauss-Seidel sweeps
  from V = 0, stop at max |dV| <= 1e-4 or after 50 sweeps.

Counting: ``backups`` counts single-state Bellman updates; ``backups_paper`` is the
reference's count, sweeps x considered states (terminal states included).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from apmdp import _core
from apmdp._arrays import as_float, as_index, as_mask
from apmdp.errors import InvalidArgumentError
from apmdp.mdp import MDP

__all__ = [
    "PAPER_FAIL_REWARD",
    "PAPER_GAMMA",
    "PAPER_GOAL_REWARD",
    "PAPER_MAX_SWEEPS",
    "PAPER_STAY_REWARD",
    "PAPER_TOL",
    "Objective",
    "Plan",
    "SolveResult",
    "SolveStatus",
    "extract_plan",
    "solve",
]

# Every default and constant below is the core's (defined once, in rust/apmdp-core vi.rs).
_STEPS = _core.options("steps")
_PAPER = _core.options("paper")

PAPER_GAMMA: float = _core.PAPER_GAMMA
PAPER_TOL: float = _PAPER.tol
PAPER_MAX_SWEEPS: int = _PAPER.max_sweeps
PAPER_GOAL_REWARD: float = _core.PAPER_GOAL_REWARD
PAPER_STAY_REWARD: float = _core.PAPER_STAY_REWARD
PAPER_FAIL_REWARD: float = _core.PAPER_FAIL_REWARD

#: Default tolerance (max |dV| of a sweep) of the exact objectives.
DEFAULT_TOL: float = _STEPS.tol
#: Default sweep cap of the exact objectives.
DEFAULT_MAX_SWEEPS: int = _STEPS.max_sweeps
#: Jacobi sweeps updating at least this many states run on several threads.
DEFAULT_PARALLEL_THRESHOLD: int = _STEPS.parallel_threshold
#: Gauss-Seidel solves updating at least this many states run on a renumbered copy.
DEFAULT_REORDER_THRESHOLD: int = _STEPS.reorder_threshold
#: Default step cap of an extracted plan (the reference's 100).
DEFAULT_MAX_PLAN_STEPS: int = (
    sys.maxsize if _STEPS.max_plan_steps is None else _STEPS.max_plan_steps
)
#: Most worker threads a solve accepts (``n_threads``; the core's ``MAX_THREADS``).
MAX_THREADS: int = _core.MAX_THREADS

#: Caps (sweeps, plan steps, thresholds) above this are the same as this: no limit.
_CAP = sys.maxsize
_METHODS = ("gauss-seidel", "jacobi")
_ORDERS = ("auto", "index", "bfs", "reverse-bfs")


def _show(value: Any) -> str:
    """``repr(value)``, at most 80 characters (error messages quote user input)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _integer(
    name: str, value: Any, *, minimum: int = 0, maximum: int | None = None, cap: int | None = None
) -> int:
    """``value`` as an int: a Python or numpy integer (not a bool) in range.

    Values above ``maximum`` are refused; values above ``cap`` (a limit that means "no
    limit" beyond it) are lowered to ``cap``.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentError(f"{name} is {_show(value)}, expected an integer >= {minimum}")
    v = int(value)
    if v < minimum:
        raise InvalidArgumentError(f"{name} is {v}, expected an integer >= {minimum}")
    if maximum is not None and v > maximum:
        raise InvalidArgumentError(f"{name} is {_show(v)}, expected at most {maximum}")
    return v if cap is None else min(v, cap)


def _real(name: str, value: Any, *, allow_inf: bool = False) -> float:
    """``value`` as a float: a Python or numpy real number (not a bool, not NaN)."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise InvalidArgumentError(f"{name} is {_show(value)}, expected a number")
    try:
        v = float(value)
    except OverflowError:
        raise InvalidArgumentError(f"{name} is {_show(value)}, too large for a float") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise InvalidArgumentError(f"{name} is {v}, expected a finite number")
    return v


def _model(value: Any) -> MDP:
    if not isinstance(value, MDP):
        raise InvalidArgumentError(f"mdp is {_show(value)}, expected an apmdp.MDP")
    return value


class Objective(StrEnum):
    """What :func:`solve` optimises.

    The core's names (``_core.OBJECTIVES``): one vocabulary for the core, :func:`solve` and
    the planners (which take ``steps`` and ``paper``).
    """

    STEPS = "steps"
    REACH = "reach"
    DISCOUNTED = "discounted"
    PAPER = "paper"


class SolveStatus(StrEnum):
    """How a solve ended: a status, not an exception."""

    CONVERGED = "converged"
    SWEEP_CAP = "sweep_cap"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class Plan:
    """The most likely execution of a policy: ``states[i]`` takes ``actions[i]``.

    Attributes:
        states: Visited states, the start first (one more than ``actions``).
        actions: Action index (among the state's rows) at each step.
        reached: Whether it ended in a stop state (target or avoid), not at the cap or at a
            state without a policy.
    """

    states: tuple[int, ...]
    actions: tuple[int, ...]
    reached: bool

    @property
    def steps(self) -> list[tuple[int, int]]:
        """The plan as ``(state, action)`` pairs from the start."""
        return list(zip(self.states, self.actions, strict=False))

    @property
    def final_state(self) -> int:
        """The state the plan ends in."""
        return self.states[-1]

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class SolveResult:
    """The result of :func:`solve`.

    Attributes:
        objective: The objective solved.
        values: Value per state. ``nan`` for states not considered (not reachable from the
            start); ``inf`` for ``steps`` states that cannot reach the target with
            probability 1 (and for avoid states); 0 for terminal states of ``discounted``.
        policy: Chosen action per state (int32), lowest index among the best; -1 for
            terminal, unsolvable and unconsidered states (with ``steps``: states from
            which the target is unreachable; the lexicographic policy elsewhere).
        sweeps: Sweeps run (the last one partly when the time limit cut it).
        backups: Single-state Bellman updates performed (``sweeps * n_updated``, unless
            the time limit cut the last sweep).
        backups_paper: Sweeps x considered states, terminals included (the reference's
            count).
        residual: Largest value change in the last sweep.
        status: Converged, sweep cap or interrupted (time limit).
        n_considered: States considered (reachable from the start, or all).
        n_updated: States updated per sweep.
        plan: The most likely execution from ``start`` (``None`` without a start). With
            ``steps`` it moves only to successors of positive ``probability`` and reaches the
            target whenever the start's probability is positive (if the most likely walk
            closes a cycle, it is the policy's shortest path to the target instead).
        seconds: Wall-clock time of the solve.
        probability: ``steps`` only (else ``None``): per state the maximal probability of
            reaching the target: exactly 1 on the states reaching it with probability 1
            (graph analysis) and on targets, exactly 0 where it is unreachable and on avoid
            states, value iteration in between; ``nan`` for states not considered.
        steps_to_end: ``steps`` only (else ``None``): per state the expected cost until the
            run ends (target, avoid, or a state of probability 0) under ``policy``: equal to
            ``values`` where the probability is 1, 0 on target and avoid states, ``inf`` on
            the other states of probability 0 (they have no action), ``nan`` for states not
            considered.
    """

    objective: Objective
    values: NDArray[np.float64]
    policy: NDArray[np.int32]
    sweeps: int
    backups: int
    backups_paper: int
    residual: float
    status: SolveStatus
    n_considered: int
    n_updated: int
    plan: Plan | None
    seconds: float
    probability: NDArray[np.float64] | None = None
    steps_to_end: NDArray[np.float64] | None = None

    @property
    def converged(self) -> bool:
        """Whether the last sweep met the tolerance."""
        return self.status is SolveStatus.CONVERGED


def _objective(objective: Objective | str) -> Objective:
    try:
        return Objective(objective)
    except ValueError:
        names = ", ".join(repr(o.value) for o in Objective)
        raise InvalidArgumentError(
            f"objective is {_show(objective)}, expected one of {names}"
        ) from None


def _start(start: Any, n: int) -> int:
    if isinstance(start, bool | np.bool_) or not isinstance(start, int | np.integer):
        raise InvalidArgumentError(f"start is {_show(start)}, expected a state index")
    if not 0 <= int(start) < n:
        raise InvalidArgumentError(f"start is {_show(int(start))}, out of range [0, {n})")
    return int(start)


def _plan(raw: tuple[NDArray[np.int64], NDArray[np.int64], bool] | None) -> Plan | None:
    if raw is None:
        return None
    states, actions, reached = raw
    return Plan(tuple(int(x) for x in states), tuple(int(x) for x in actions), bool(reached))


def solve(
    mdp: MDP,
    *,
    objective: Objective | str = Objective.STEPS,
    target: ArrayLike | None = None,
    avoid: ArrayLike | None = None,
    start: int | None = None,
    gamma: float | None = None,
    reward: ArrayLike | None = None,
    arrival_reward: ArrayLike | None = None,
    tol: float | None = None,
    max_sweeps: int | None = None,
    method: str | None = None,
    order: str | ArrayLike = "auto",
    v0: float | ArrayLike | None = None,
    n_threads: int | None = None,
    parallel_threshold: int = DEFAULT_PARALLEL_THRESHOLD,
    time_limit: float | None = None,
    max_plan_steps: int = DEFAULT_MAX_PLAN_STEPS,
    reorder_threshold: int = DEFAULT_REORDER_THRESHOLD,
) -> SolveResult:
    """Solves ``mdp`` by value iteration (GIL released; Ctrl-C raises KeyboardInterrupt).

    Every phase of the solve (graph analyses, reordering, sweeps, plan extraction) polls
    for Ctrl-C, so ``KeyboardInterrupt`` is raised within milliseconds at any moment.

    Args:
        mdp: The model (built once, solved many times with different masks).
        objective: ``"steps"`` (default), ``"reach"``, ``"discounted"`` or ``"paper"``.
        target: Bool mask of target (goal) states, absorbing; needed except for
            ``discounted``.
        avoid: Bool mask of absorbing failure states.
        start: If given, only states reachable from it through non-terminal states are
            considered (the reference's "reachable states by BFS from the start"), and the
            plan from it is extracted.
        gamma: Discount of ``discounted`` / ``paper`` (default 0.99), in (0, 1].
        reward: Per-row reward of ``discounted`` (default 0).
        arrival_reward: Per-state reward on entering a state, ``discounted`` (default 0).
        tol: Stop when no value changes by more than this in a sweep (default 1e-10;
            ``paper``: 1e-4); finite, >= 0.
        max_sweeps: Sweep cap (default 1,000,000; ``paper``: 50); any integer >= 0 (above
            ``sys.maxsize`` means no cap).
        method: ``"gauss-seidel"`` (default, in place) or ``"jacobi"``.
        order: Sweep order: ``"auto"`` (reverse BFS from the target; ``paper``: BFS from the
            start), ``"index"``, ``"bfs"`` (from the start), ``"reverse-bfs"``, or an array of
            distinct states (updated states it omits follow in index order).
        v0: Initial value (a number or one per state). Default: ``steps`` without costs
            starts from the shortest-path length (a lower bound, exact when deterministic),
            every other objective from 0.
        n_threads: Threads for parallel Jacobi sweeps (default: all cores), 1 to
            :data:`MAX_THREADS` (1024). The pool never gets more threads than the machine's
            available parallelism or than there are blocks of 4096 updated states (results
            do not depend on the thread count).
        parallel_threshold: Jacobi sweeps over at least this many states run in parallel.
        time_limit: Seconds (``inf``: none); checked before and inside every sweep; past it
            the solve stops with status ``interrupted``.
        max_plan_steps: Step cap of the extracted plan (the reference uses 100). A plan
            never takes more steps than the MDP has states (a longer walk only repeats a
            cycle), so any integer >= 0 is safe.
        reorder_threshold: Gauss-Seidel over at least this many states, in an order other
            than ascending index, runs on a copy of the model renumbered in sweep order
            (identical results, sequential memory access).

    Returns:
        The values, greedy policy, counts, status and plan.

    Raises:
        InvalidArgumentError: A bad mask, option or start state, or an argument of the wrong
            type (the message names it).
        InvalidModelError: ``steps`` on an MDP with a cost <= 0 (the message names the row).
        KeyboardInterrupt: On Ctrl-C.
    """
    mdp = _model(mdp)
    obj = _objective(objective)
    n = mdp.n_states
    tgt = None if target is None else as_mask("target", target, n)
    avd = None if avoid is None else as_mask("avoid", avoid, n)
    if start is not None:
        start = _start(start, n)
    paper = obj is Objective.PAPER
    if paper and (reward is not None or arrival_reward is not None):
        raise InvalidArgumentError(
            "objective 'paper' fixes the rewards: pass no reward or arrival_reward"
        )
    if obj in (Objective.STEPS, Objective.REACH) and (
        reward is not None or arrival_reward is not None
    ):
        raise InvalidArgumentError(f"objective {obj.value!r} takes no reward; use the MDP's cost")
    if paper and tgt is None:
        raise InvalidArgumentError("objective 'paper' needs a target mask")
    gamma_f = None if gamma is None else _real("gamma", gamma)
    core_objective = obj.value
    arrival = (
        None if arrival_reward is None else as_float("arrival_reward", arrival_reward, length=n)
    )
    if paper and gamma_f is not None and gamma_f != PAPER_GAMMA:
        # The paper's rewards under another discount: the core's discounted objective.
        core_objective = Objective.DISCOUNTED.value
        arrival = np.full(n, PAPER_STAY_REWARD)
        if avd is not None:
            arrival[avd] = PAPER_FAIL_REWARD
        arrival[tgt] = PAPER_GOAL_REWARD
    rew = None if reward is None else as_float("reward", reward, length=mdp.n_rows)
    tol_f = None if tol is None else _real("tol", tol)
    sweeps_cap = None if max_sweeps is None else _integer("max_sweeps", max_sweeps, cap=_CAP)
    if core_objective != obj.value:  # the paper's settings, under another discount
        tol_f = PAPER_TOL if tol_f is None else tol_f
        sweeps_cap = PAPER_MAX_SWEEPS if sweeps_cap is None else sweeps_cap
    plan_cap = _integer("max_plan_steps", max_plan_steps, cap=_CAP)
    if method is None:
        method = "gauss-seidel"
    if not isinstance(method, str) or method not in _METHODS:
        names = ", ".join(repr(m) for m in _METHODS)
        raise InvalidArgumentError(f"method is {_show(method)}, expected one of {names}")
    threads = (
        0 if n_threads is None else _integer("n_threads", n_threads, minimum=1, maximum=MAX_THREADS)
    )
    reorder = _integer("reorder_threshold", reorder_threshold, cap=_CAP)
    parallel = _integer("parallel_threshold", parallel_threshold, cap=_CAP)
    limit: float | None = None
    if time_limit is not None:
        limit = _real("time_limit", time_limit, allow_inf=True)
        if limit < 0:
            raise InvalidArgumentError(f"time_limit is {limit}, expected a number >= 0 (seconds)")
        if math.isinf(limit):
            limit = None
    order_name = "auto"
    order_array = None
    if isinstance(order, str):
        if order not in _ORDERS:
            names = ", ".join(repr(o) for o in _ORDERS)
            raise InvalidArgumentError(
                f"order is {_show(order)}, expected one of {names} or an array of states"
            )
        order_name = order
        if paper and order == "auto" and core_objective != obj.value:
            order_name = "bfs" if start is not None else "index"  # what 'paper' means by auto
    else:
        order_array = as_index("order", order)
    v0_const: float | None = None
    v0_array = None
    if v0 is not None:
        if isinstance(v0, str | bytes) or np.ndim(v0) == 0:
            if isinstance(v0, bool | np.bool_) or not isinstance(
                v0, int | float | np.integer | np.floating
            ):
                raise InvalidArgumentError(f"v0 is {_show(v0)}, expected a number or an array")
            v0_const = _real("v0", v0)
        else:
            v0_array = as_float("v0", v0, length=n)
    t0 = time.perf_counter()
    raw = _core.solve(
        mdp._core,
        core_objective,
        target=tgt,
        avoid=avd,
        start=start,
        gamma=gamma_f,
        row_reward=rew,
        arrival_reward=arrival,
        tol=tol_f,
        max_sweeps=sweeps_cap,
        method=method,
        order=order_name,
        order_array=order_array,
        v0=v0_const,
        v0_array=v0_array,
        n_threads=threads,
        parallel_threshold=parallel,
        time_limit=limit,
        max_plan_steps=plan_cap,
        reorder_threshold=reorder,
        lexicographic=obj is Objective.STEPS,
    )
    seconds = time.perf_counter() - t0
    return SolveResult(
        objective=obj,
        values=raw.values,
        policy=raw.policy,
        sweeps=raw.sweeps,
        backups=raw.backups,
        backups_paper=raw.backups_paper,
        residual=raw.residual,
        status=SolveStatus(raw.status),
        n_considered=raw.n_considered,
        n_updated=raw.n_updated,
        plan=_plan(raw.plan),
        seconds=seconds,
        probability=raw.probability,
        steps_to_end=raw.steps_to_end,
    )


def extract_plan(
    mdp: MDP,
    policy: ArrayLike,
    start: int,
    *,
    stop: ArrayLike,
    max_steps: int = DEFAULT_MAX_PLAN_STEPS,
) -> Plan:
    """The most likely execution of ``policy`` from ``start``.

    Follows the policy, always to the most likely successor (the first listed among equally
    likely ones), until a ``stop`` state, a state whose action is negative, or
    ``max_steps`` steps.

    Args:
        mdp: The model.
        policy: Action per state (negative: none).
        start: The start state.
        stop: Bool mask of states where the plan ends.
        max_steps: Step cap: any integer >= 0; a plan never takes more steps than the MDP
            has states (a longer walk only repeats a cycle).

    Returns:
        The plan.

    Raises:
        InvalidArgumentError: Bad lengths or types, or a start out of range.
    """
    mdp = _model(mdp)
    n = mdp.n_states
    pol = as_index("policy", policy)
    if pol.shape[0] != n:
        raise InvalidArgumentError(f"policy has length {pol.shape[0]}, expected {n}")
    if pol.size and (int(pol.min()) < -(2**31) or int(pol.max()) >= 2**31):
        bad = int(pol.min()) if int(pol.min()) < -(2**31) else int(pol.max())
        raise InvalidArgumentError(f"policy holds {bad}, out of the action range of int32")
    steps = _integer("max_steps", max_steps, cap=_CAP)
    raw = _core.extract_plan(
        mdp._core,
        np.ascontiguousarray(pol, dtype=np.int32),
        _start(start, n),
        as_mask("stop", stop, n),
        max_steps=steps,
    )
    return _plan(raw)  # type: ignore[return-value]
