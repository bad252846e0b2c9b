"""``plan(world, task, ...)``: the one entry point of both planners."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from apmdp.env.world import World
from apmdp.errors import (
    AutomatonTooLargeError,
    InvalidArgumentError,
    PlanCheckError,
    UnsupportedTaskError,
)
from apmdp.limits import format_value
from apmdp.ltl import DEFAULT_MAX_STATES, DEFAULT_TIME_LIMIT
from apmdp.plan.apmdp import ApmdpPlan, plan_apmdp
from apmdp.plan.check import check, replay
from apmdp.plan.hierarchy import hierarchy_of
from apmdp.plan.pmdp import plan_pmdp
from apmdp.plan.result import PlanResult, PlanStats, PlanStatus
from apmdp.plan.solver import OBJECTIVES, Solver, SolverSettings
from apmdp.plan.task import TaskData, prepare_task

__all__ = ["METHODS", "plan"]

#: Planner names accepted by :func:`plan`.
METHODS = ("apmdp", "pmdp", "apmdp-level0")

_LEVEL_RULES = ("semantic", "syntactic")
#: Largest slip for which the intended move stays the most likely outcome (north/south
#: slip to west/east with slip/2 each: 1 - slip > slip / 2).
MAX_SLIP = 2.0 / 3.0
_REFINES = ("hop", "corridor")
#: The largest count option (the core takes 64-bit counts; no plan comes near it).
_MAX_COUNT = 2**63 - 1


def _check_world(world: object) -> World:
    """``world`` itself, or an :class:`InvalidArgumentError` saying what it is instead."""
    if isinstance(world, World):
        return world
    hint = ""
    if isinstance(world, str):
        hint = f" (a world named on the command line is apmdp.worlds.get({format_value(world)}))"
    kind = "None" if world is None else f"a {type(world).__name__} {format_value(world)}"
    raise InvalidArgumentError(f"world is {kind}, expected an apmdp World{hint}")


def _start_index(world: World, start: Any) -> tuple[int, tuple[int, int, int]]:
    """The start's free-cell index and cell; integers only (no float is rounded)."""
    if start is None:
        return world.start_index, world.start
    cell = world._check_cell(start, "start")
    return world.index_of(cell), cell


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: object) -> bool:
    return _is_int(value) or isinstance(value, (float, np.floating))


def _choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in choices:
        raise InvalidArgumentError(
            f"{name} is {format_value(value)}, expected one of {', '.join(choices)}"
        )


def _validate(
    method: str, objective: str, level_rule: str, slip: float, max_paths: Any, max_plan_steps: Any
) -> None:
    _choice("method", method, METHODS)
    _choice("objective", objective, OBJECTIVES)
    _choice("level_rule", level_rule, _LEVEL_RULES)
    if not (_is_real(slip) and 0.0 <= float(slip) < MAX_SLIP):
        raise InvalidArgumentError(
            f"slip is {format_value(slip)}, expected a probability in [0, {MAX_SLIP:.4f}): "
            "beyond it a slip is likelier than the intended move and the most likely "
            "execution of a policy is no plan"
        )
    for name, value in (("max_paths", max_paths), ("max_plan_steps", max_plan_steps)):
        if value is not None and (not _is_int(value) or not 1 <= value <= _MAX_COUNT):
            raise InvalidArgumentError(
                f"{name} is {format_value(value)}, expected a positive int (at most 2**63 - 1) "
                "or None"
            )


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} is {format_value(value)}, expected True or False")
    return bool(value)


def plan(
    world: Any,
    task: Any,
    *,
    method: str = "apmdp",
    objective: str = "steps",
    start: Any = None,
    slip: float | None = None,
    level_rule: str = "semantic",
    landmarks: bool = True,
    refine: str = "hop",
    max_paths: int | None = 1000,
    max_plan_steps: int | None = None,
    check_plan: bool = True,
    max_states: int = DEFAULT_MAX_STATES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> PlanResult:
    """Plan for an LTL task in a world.

    Args:
        world: an apmdp world (``apmdp.worlds.get("e1")``, ...).
        task: LTL text, an :class:`apmdp.ltl.Formula` or a planning automaton built over
            ``world.letters(...)``.
        method: ``"apmdp"`` (abstractions), ``"pmdp"`` (the flat product) or
            ``"apmdp-level0"`` (the paper's ablation: AP-MDP's decomposition, every
            sub-problem at level 0).
        objective: ``"steps"`` (minimum expected number of actions) or ``"paper"`` (the
            reference's discounted reward and value-iteration settings).
        start: the start cell ``(x, y, z)``; default ``world.start``.
        slip: the slip probability (default: the world's own; 0: deterministic). With
            ``slip > 0`` P-MDP returns a policy over the product and the plan is its most
            likely execution; AP-MDP solves every sub-problem at level 0 on the slippery
            world (the abstract levels assume deterministic abstract actions).
        level_rule: AP-MDP's level of a sub-problem: ``"semantic"`` (the highest level
            whose blocks determine both guards) or ``"syntactic"`` (the paper's: the lowest
            level of the propositions the guards mention).
        landmarks: AP-MDP's landmark abstraction (reach a goal cell's room on the room
            graph, then plan inside the room).
        refine: how AP-MDP refines an abstract plan one level down: ``"hop"`` (default,
            the reference's: one sub-problem per abstract action, "reach the next block,
            stay in this one", solved on the room's own small model) or ``"corridor"`` (one
            sub-problem "reach the goal through the plan's blocks": fewer solves, more
            backups, and a plan never longer than the hops').
        max_paths: AP-MDP's bound on the automaton paths tried (``None``: all). Reported
            in ``stats.paths_truncated``; a truncated search still falls back to P-MDP
            rather than report a wrong ``infeasible``.
        max_plan_steps: step cap of extracted plans; default: 100 with ``"paper"`` (the
            reference's), the number of states otherwise.
        check_plan: run :func:`apmdp.plan.check` on the plan (default).
        max_states: the automaton translation's state budget (text and Formula tasks).
        time_limit: the automaton translation's time budget in seconds (``None``: none).
            Past either budget the result has status ``budget`` and its note says which
            limit and how to raise it. The solves have their own sweep caps.

    Returns:
        The :class:`PlanResult`.

    Raises:
        ParseError: the task text does not parse.
        UnknownPropositionError: the task names a proposition the world lacks.
        CellError: the start is not a free cell, or not three integers (a float such as
            1.9999 is refused, never rounded).
        InvalidArgumentError: the world is not a :class:`~apmdp.World`, the task is not
            text, a Formula or an automaton, or an option has a bad value or type (slip
            not a number in range, a bool for a count, a string for a flag, ...).
        PlanCheckError: a plan failed the independent check (a bug in apmdp).
    """
    world = _check_world(world)
    if slip is None:
        slip = world.slip
    _validate(method, objective, level_rule, slip, max_paths, max_plan_steps)
    _choice("refine", refine, _REFINES)
    landmarks = _flag("landmarks", landmarks)
    check_plan = _flag("check_plan", check_plan)
    slip = float(slip)
    if max_paths is not None:
        max_paths = int(max_paths)
    if max_plan_steps is not None:
        max_plan_steps = int(max_plan_steps)
    stats = PlanStats(method=method, objective=objective)
    t_start = time.perf_counter()
    start_index, start_cell = _start_index(world, start)
    t0 = time.perf_counter()
    text = str(task) if not hasattr(task, "delta") else str(getattr(task, "formula", "<automaton>"))
    try:
        data = prepare_task(world, task, max_states=max_states, time_limit=time_limit)
        require = getattr(data.automaton, "require_supported", None)
        if require is not None:
            require()
    except (UnsupportedTaskError, AutomatonTooLargeError) as exc:
        stats.add_time("automaton", time.perf_counter() - t0)
        stats.note = str(exc)
        stats.seconds["total"] = time.perf_counter() - t_start
        status = (
            PlanStatus.UNSUPPORTED if isinstance(exc, UnsupportedTaskError) else PlanStatus.BUDGET
        )
        return PlanResult(status, [start_cell], [], [], text, stats)
    stats.add_time("automaton", time.perf_counter() - t0)
    stats.sizes["automaton_states"] = int(data.delta.shape[0])
    stats.sizes["letters"] = int(data.delta.shape[1])
    if max_plan_steps is None and objective == "paper":
        max_plan_steps = 100
    settings = SolverSettings(objective=objective, max_plan_steps=max_plan_steps)
    result = _plan(
        world,
        data,
        start_index,
        start_cell,
        settings,
        stats,
        method=method,
        slip=slip,
        level_rule=level_rule,
        landmarks=landmarks,
        refine=refine,
        max_paths=max_paths,
    )
    stats.length = result.length
    if check_plan and result.status is PlanStatus.SOLVED:
        t1 = time.perf_counter()
        _check(world, result, data)
        stats.add_time("check", time.perf_counter() - t1)
    stats.seconds["total"] = time.perf_counter() - t_start
    return result


def _check(world: Any, result: PlanResult, data: TaskData) -> None:
    if data.formula is not None:
        report = check(world, result, data.formula)
        if not report.ok:
            raise PlanCheckError(
                f"{result.stats.method} plan for {data.text} failed the check: {report.reason}"
            )
        return
    reason = replay(world, result)
    if reason:
        raise PlanCheckError(f"{result.stats.method} plan failed the replay: {reason}")
    trace = [int(data.letter_of_cell[world.index_of(c)]) for c in result.cells]
    q = data.q0
    for letter in trace:
        q = int(data.delta[q, letter])
    if q != data.accepting:
        raise PlanCheckError(
            f"{result.stats.method} plan does not drive the automaton to its accepting state"
        )


def _plan(
    world: Any,
    data: TaskData,
    start: int,
    start_cell: tuple[int, int, int],
    settings: SolverSettings,
    stats: PlanStats,
    *,
    method: str,
    slip: float,
    level_rule: str,
    landmarks: bool,
    refine: str,
    max_paths: int | None,
) -> PlanResult:
    from apmdp.env.actions import ACTIONS

    q_init = data.q_after(start)
    if q_init == data.accepting:
        stats.already_satisfied = True
        return PlanResult(
            PlanStatus.SOLVED,
            [start_cell],
            [],
            [q_init],
            data.text,
            stats,
            policy={} if slip > 0 else None,
            expected_steps=0.0 if settings.objective == "steps" else None,
        )
    if q_init == data.rejecting:
        stats.note = (
            "the automaton rejects after reading the start cell: no plan can satisfy the task"
        )
        return PlanResult(PlanStatus.INFEASIBLE, [start_cell], [], [q_init], data.text, stats)
    solver = Solver(settings, stats)
    t0 = time.perf_counter()
    world_mdp = world.to_mdp(slip)
    stats.add_time("build", time.perf_counter() - t0)
    found: Any = None
    policy = None
    expected: float | None = None
    if method == "pmdp":
        found = plan_pmdp(world_mdp, data, start, solver, stats)
    else:
        rule = "level0" if method == "apmdp-level0" or slip > 0 else level_rule
        if slip > 0:
            stats.note = "slippery world: every AP-MDP sub-problem solved at level 0"
        found = plan_apmdp(
            world,
            hierarchy_of(world),
            data,
            start,
            solver,
            stats,
            level_rule=rule,
            landmarks=landmarks,
            max_paths=max_paths,
            world_mdp=world_mdp if slip > 0 else None,
            refine=refine,
        )
        if found is None:
            stats.fallbacks.append("no automaton path succeeded: P-MDP on the whole task")
            found = plan_pmdp(world_mdp, data, start, solver, stats)
    if found is None:
        status = _failure_status(world_mdp, data, start, settings)
        if status is PlanStatus.INFEASIBLE and slip > 0:
            stats.note = "no policy completes the task with probability 1 from the start"
        elif status is PlanStatus.INFEASIBLE:
            stats.note = "no plan exists from the start"
        else:
            stats.note = (
                "a plan exists but the solver's budget (sweep cap or plan step cap) "
                "stopped before one was found"
            )
        return PlanResult(status, [start_cell], [], [q_init], data.text, stats)
    if isinstance(found, ApmdpPlan):
        policy = found.policy
    elif slip > 0:
        policy = {}
        for q in np.unique(found.product_q):
            sel = found.product_q == q
            row = np.full(world_mdp.n_states, -1, dtype=np.int64)
            row[found.product_cell[sel]] = found.policy[sel]
            policy[int(q)] = row.tolist()
    if settings.objective == "steps":
        if hasattr(found, "expected"):
            expected = float(found.expected)
        elif slip == 0:
            expected = float(len(found.actions))
    t1 = time.perf_counter()
    cells: list[tuple[int, int, int]] = []
    for c in found.cells:
        x, y, z = world.cell_at(c)
        cells.append((int(x), int(y), int(z)))
    actions = [ACTIONS[a] for a in found.actions]
    stats.add_time("extract", time.perf_counter() - t1)
    return PlanResult(
        PlanStatus.SOLVED,
        cells,
        actions,
        list(found.states),
        data.text,
        stats,
        policy=policy,
        expected_steps=expected,
    )


def _failure_status(
    world_mdp: Any, data: TaskData, start: int, settings: SolverSettings
) -> PlanStatus:
    """Infeasible when no plan exists at all; budget when one exists but was missed.

    Decided by an exact P-MDP solve (``steps``, plan cap: the product's size) whose
    counts are not added to the call's stats.
    """
    probe = PlanStats(method="pmdp", objective="steps")
    solver = Solver(SolverSettings("steps"), probe)
    exact = plan_pmdp(world_mdp, data, start, solver, probe)
    if exact is not None or np.isfinite(solver.last_start_value):
        return PlanStatus.BUDGET
    return PlanStatus.INFEASIBLE
