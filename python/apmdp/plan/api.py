"""``plan(world, task, ...)``: the one entry point of both planners."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from apmdp.env.world import World
from apmdp.errors import (
    AutomatonTooLargeError,
    PlanCheckError,
    UnsupportedTaskError,
)
from apmdp.limits import format_value
from apmdp.ltl import DEFAULT_MAX_STATES, DEFAULT_TIME_LIMIT, Formula
from apmdp.mdp import MDP
from apmdp.plan.apmdp import ApmdpPlan, edge_guards_of, plan_apmdp
from apmdp.plan.check import CheckReport, check, replay
from apmdp.plan.context import context_of
from apmdp.plan.evaluate import evaluate_from_index, format_probability
from apmdp.plan.options import MAX_SLIP, LevelRule, Method, Objective, PlanOptions, Refine
from apmdp.plan.pmdp import ProductPlan, plan_pmdp
from apmdp.plan.result import Optimum, PlanResult, PlanStats, PlanStatus, gap
from apmdp.plan.slippery import SlipperyPlan, plan_slippery
from apmdp.plan.solver import Solver, SolverSettings
from apmdp.plan.task import Task, TaskSpec, build_task, check_world

__all__ = ["MAX_SLIP", "METHODS", "plan"]

#: Planner names accepted by :func:`plan` (the values of :class:`~apmdp.plan.options.Method`).
METHODS = tuple(m.value for m in Method)


def _start_index(world: World, start: Any) -> tuple[int, tuple[int, int, int]]:
    """The start's free-cell index and cell; integers only (no float is rounded)."""
    if start is None:
        return world.start_index, world.start
    cell = world._check_cell(start, "start")
    return world.index_of(cell), cell


def _text_of(task: object) -> str:
    """The task's text for a result whose Task could not be built."""
    if isinstance(task, Task):
        return task.text
    formula = getattr(task, "formula", task)
    return str(formula) if isinstance(formula, (str, Formula)) else "<automaton>"


def plan(
    world: World,
    task: TaskSpec,
    *,
    method: Method | str = Method.APMDP,
    objective: Objective | str = Objective.STEPS,
    start: Any = None,
    start_state: int | None = None,
    slip: float | None = None,
    level_rule: LevelRule | str = LevelRule.SEMANTIC,
    landmarks: bool = True,
    refine: Refine | str = Refine.HOP,
    max_paths: int | None = 1000,
    max_plan_steps: int | None = None,
    check_plan: bool = True,
    optimum: bool = False,
    max_states: int = DEFAULT_MAX_STATES,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
) -> PlanResult:
    """Plan for an LTL task in a world.

    Args:
        world: an apmdp world (``apmdp.worlds.get("e1")``, ...).
        task: a :class:`~apmdp.plan.task.Task` built for this world by
            :func:`apmdp.task`, or what one is built from (once, here): LTL text, an
            :class:`apmdp.ltl.Formula` or a planning automaton.
        method: ``"apmdp"`` (abstractions), ``"pmdp"`` (the flat product) or
            ``"apmdp-level0"`` (the paper's ablation: AP-MDP's decomposition, every
            sub-problem at level 0); see :class:`~apmdp.plan.options.Method`.
        objective: ``"steps"`` (minimum expected number of actions) or ``"paper"`` (the
            reference's discounted reward and value-iteration settings).
        start: the start cell ``(x, y, z)``; default ``world.start``.
        start_state: the automaton state to start in, the state *after* the start cell
            has been read (default: the task's initial state followed by the start cell's
            letter). A plan from ``(start, start_state)`` is a plan for what is left of the
            task there (the drone re-plans so after a slip); it is checked by replaying it
            from ``start`` and running the automaton from ``start_state`` to acceptance
            (not the formula, which needs what led to ``start_state``).
        slip: the slip probability (default: the world's own; 0: deterministic). With
            ``slip > 0`` P-MDP returns a policy over the product and the plan is its most
            likely execution; AP-MDP (``level_rule="semantic"``, ``objective="steps"``)
            solves each automaton edge as a semi-MDP over room options
            (:mod:`apmdp.plan.slippery`), returns the hierarchical policy over (cell,
            automaton state) they compose and plans its nominal execution (the syntactic
            rule, the paper's objective and ``apmdp-level0`` solve every sub-problem at
            level 0 on the slippery world). Either way ``expected_steps`` and
            ``success_probability`` are the returned policy's, evaluated exactly.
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
        check_plan: run the independent check on a solved plan (default): it starts at
            ``start``, its moves replay, and the formula holds on its trace (the
            automaton's run with ``start_state``); its report is ``result.check``
            (``None`` when not checked).
        optimum: also plan the task with P-MDP (exact: the optimum) after this call, and
            report its expected steps, success probability and this plan's gap to it in
            ``stats.optimum`` (:class:`~apmdp.plan.result.Optimum`; not counted in this
            call's phases, counts or ``total``). AP-MDP's safety net on a slippery world,
            which plans P-MDP anyway, fills it in too.
        max_states: the automaton translation's state budget (text and Formula tasks).
        time_limit: the automaton translation's time budget in seconds (``None``: none).
            Past either budget the result has status ``budget`` (and no ``task``) and its
            note says which limit and how to raise it. The solves have their own sweep
            caps.

    Returns:
        The :class:`PlanResult`; ``result.task`` is the Task planned, ``result.check`` the
        check's report.

    Raises:
        ParseError: the task text does not parse.
        UnknownPropositionError: the task names a proposition the world lacks.
        CellError: the start is not a free cell, or not three integers (a float such as
            1.9999 is refused, never rounded).
        InvalidArgumentError: the world is not a :class:`~apmdp.World`, the task is not
            text, a Formula, an automaton or a Task (or a Task built for a world with
            other letters), ``start_state`` is not a state of the task, or an option has
            a bad value or type (slip not a number in range, a bool for a count, a string
            for a flag, ...).
        PlanCheckError: a plan failed the independent check (a bug in apmdp).
    """
    world = check_world(world)
    options = PlanOptions.of(
        method=method,
        objective=objective,
        slip=world.slip if slip is None else slip,
        level_rule=level_rule,
        landmarks=landmarks,
        refine=refine,
        max_paths=max_paths,
        max_plan_steps=max_plan_steps,
        check_plan=check_plan,
        optimum=optimum,
    )
    stats = PlanStats(method=options.method.value, objective=options.objective.value)
    t_start = time.perf_counter()
    start_index, start_cell = _start_index(world, start)
    t0 = time.perf_counter()
    built: Task | None = None
    try:
        built = build_task(world, task, max_states=max_states, time_limit=time_limit)
        built.automaton.require_supported()
    except (UnsupportedTaskError, AutomatonTooLargeError) as exc:
        stats.add_time("automaton", time.perf_counter() - t0)
        stats.note = str(exc)
        stats.seconds["total"] = time.perf_counter() - t_start
        status = (
            PlanStatus.UNSUPPORTED if isinstance(exc, UnsupportedTaskError) else PlanStatus.BUDGET
        )
        return PlanResult(status, [start_cell], [], [], built, stats, task_text=_text_of(task))
    planned = built
    q_start = None if start_state is None else built.check_state(start_state)
    if q_start is not None:
        planned = built.started_at(q_start)
    stats.add_time("automaton", time.perf_counter() - t0)
    stats.sizes["automaton_states"] = built.n_states
    stats.sizes["letters"] = int(built.delta.shape[1])
    settings = SolverSettings(objective=options.objective, max_plan_steps=options.max_plan_steps)
    result = _plan(world, planned, start_index, start_cell, settings, stats, options)
    if options.slip > 0 and result.status is PlanStatus.SOLVED and result.policy is not None:
        _evaluate_result(world, planned, start_index, options.slip, result)
        if options.method is not Method.PMDP and result.success_probability != 1.0:
            result = _safer(world, planned, start_index, start_cell, settings, options, result)
    result.task = built  # the caller's Task, not the started copy planned from start_state
    stats.length = result.length
    if options.check_plan and result.status is PlanStatus.SOLVED:
        t1 = time.perf_counter()
        result.check = _check(world, result, built, start_cell, q_start)
        stats.add_time("check", time.perf_counter() - t1)
    stats.seconds["total"] = time.perf_counter() - t_start
    if options.optimum and stats.optimum is None:
        stats.optimum = _optimum(world, planned, start_index, start_cell, settings, options, result)
    elif stats.optimum is not None:  # the safety net's P-MDP: the gap to the result returned
        best = stats.optimum.expected_steps
        stats.optimum = replace(stats.optimum, gap=gap(result.expected_steps, best))
    return result


def _optimum(
    world: World,
    task: Task,
    start: int,
    start_cell: tuple[int, int, int],
    settings: SolverSettings,
    options: PlanOptions,
    result: PlanResult,
) -> Optimum:
    """P-MDP's answer to the task planned (``optimum=True``), beside ``result``.

    P-MDP plans with its own stats (none of its counts or times enter the call's), and on
    a slippery world its policy is evaluated exactly as the result's was.
    """
    t0 = time.perf_counter()
    if options.method is Method.PMDP:
        exact = result
    else:
        probe = PlanStats(method=Method.PMDP.value, objective=options.objective.value)
        pmdp_options = replace(options, method=Method.PMDP, optimum=False)
        exact = _plan(world, task, start, start_cell, settings, probe, pmdp_options)
        if options.slip > 0 and exact.status is PlanStatus.SOLVED and exact.policy is not None:
            _evaluate_result(world, task, start, options.slip, exact)
    best = exact.expected_steps
    return Optimum(
        expected_steps=best,
        success_probability=exact.success_probability,
        status=exact.status.value,
        gap=gap(result.expected_steps, best),
        seconds=time.perf_counter() - t0,
    )


def _safer(
    world: World,
    task: Task,
    start: int,
    start_cell: tuple[int, int, int],
    settings: SolverSettings,
    options: PlanOptions,
    result: PlanResult,
) -> PlanResult:
    """Safety net: an AP-MDP policy that may fail is compared with P-MDP's.

    P-MDP (the complete route, :func:`apmdp.plan.pmdp.plan_pmdp`) maximises the
    probability of completing the task first, so where AP-MDP's policy completes it with
    a probability below 1, P-MDP is planned and its policy evaluated exactly; the policy
    with the higher success probability is returned (AP-MDP's on a tie), and
    ``stats.fallbacks`` says which. The comparison decides the plan, so its evaluation is
    planning work, timed as ``stats.seconds["safety"]`` (not ``"evaluate"``, the
    reporting of the returned policy); P-MDP's build and solve count as usual.
    """
    stats = result.stats
    note, evaluated = stats.note, stats.sizes.get("evaluated_states", 0)
    alt = _plan(
        world, task, start, start_cell, settings, stats, replace(options, method=Method.PMDP)
    )
    stats.note = note
    p_old = result.success_probability or 0.0
    if alt.status is not PlanStatus.SOLVED or alt.policy is None:
        stats.fallbacks.append(
            f"the AP-MDP policy completes the task with probability "
            f"{format_probability(p_old)}; P-MDP found no plan: the AP-MDP policy kept"
        )
        return result
    _evaluate_result(world, task, start, options.slip, alt, phase="safety")
    stats.optimum = Optimum(
        alt.expected_steps, alt.success_probability, alt.status.value, None, None
    )
    p_new = alt.success_probability or 0.0
    if not p_new > p_old:  # (called only when AP-MDP's is below 1: no tie at 1 to break)
        stats.sizes["evaluated_states"] = evaluated
        stats.fallbacks.append(
            f"the AP-MDP policy completes the task with probability "
            f"{format_probability(p_old)}, P-MDP's {format_probability(p_new)}: "
            "the AP-MDP policy kept"
        )
        return result
    stats.fallbacks.append(
        f"the AP-MDP policy completes the task with probability "
        f"{format_probability(p_old)}: P-MDP's policy ({format_probability(p_new)}) kept"
    )
    stats.note = "slippery world: P-MDP's policy (safer than AP-MDP's)"
    if alt.success_probability != 1.0:
        stats.note += f"; {_risk(p_new)}"
    return alt


def _risk(probability: float) -> str:
    """The note's words for a policy that completes the task with ``probability`` < 1."""
    return f"the policy completes the task with probability {format_probability(probability)} < 1"


def _evaluate_result(
    world: World,
    task: Task,
    start: int,
    slip: float,
    result: PlanResult,
    *,
    phase: str = "evaluate",
) -> None:
    """Evaluate a slippery plan's policy exactly and record what it achieves.

    ``result.expected_steps`` becomes the policy's evaluated expected number of moves
    (``None`` when it completes the task with probability below 1) and
    ``result.success_probability`` its probability of completing the task; below 1,
    ``stats.note`` says so (the status stays solved: the policy is returned, not called
    safe), except in the ``"safety"`` phase (:func:`_safer` words the note). Timed in
    ``stats.seconds[phase]``: ``"evaluate"`` (reporting the returned policy) or
    ``"safety"`` (a comparison that decides the plan); its solves are not counted in the
    stats' backups or solves.
    """
    stats = result.stats
    t0 = time.perf_counter()
    value = evaluate_from_index(world, task, result.policy or {}, start, slip)
    stats.add_time(phase, time.perf_counter() - t0)
    stats.sizes["evaluated_states"] = value.chain_states
    result.success_probability = value.success_probability
    result.expected_steps = value.expected_steps
    if not value.safe and phase == "evaluate":
        risky = _risk(value.success_probability)
        stats.note = f"{stats.note}; {risky}" if stats.note else risky


def _check(
    world: World,
    result: PlanResult,
    task: Task,
    start_cell: tuple[int, int, int],
    start_state: int | None,
) -> CheckReport:
    """The independent check of a solved plan; a failure is a bug and raises.

    Always: the plan starts at the requested start cell (``result.cells[0]``), and its
    moves replay to its cells by the rule of ``World.step`` (:func:`apmdp.plan.check`).
    Then, with the task's formula and no ``start_state``: the formula holds on the plan's
    trace (the world's own labels, the lasso evaluator). With an automaton without a
    formula: the task's automaton, run from its initial state on the letters of every
    cell of the plan, ends in its accepting state. With ``start_state`` (a plan for what
    is left of the task there): the automaton, run from ``start_state`` on the letters of
    the cells after the start cell, ends in its accepting state; what led to
    ``start_state`` (the cells before the start) is the caller's, and not checked, nor is
    the formula, which needs that history.
    """
    cells0 = result.cells[0] if result.cells else None
    if cells0 is None or tuple(int(v) for v in cells0) != tuple(start_cell):
        raise PlanCheckError(
            f"{result.stats.method} plan starts at {format_value(cells0)}, not at the "
            f"requested start {format_value(start_cell)}"
        )
    if task.formula is not None and start_state is None:
        report = check(world, result, task.formula)
        if not report.ok:
            raise PlanCheckError(
                f"{result.stats.method} plan for {task.text} failed the check: {report.reason}"
            )
        return report
    reason = replay(world, result)
    if reason:
        raise PlanCheckError(f"{result.stats.method} plan failed the replay: {reason}")
    cells = np.array([world.index_of(c) for c in result.cells], dtype=np.int64)
    q = task._run(cells, task.q0) if start_state is None else task._run(cells[1:], start_state)
    if q != task.accepting:
        raise PlanCheckError(
            f"{result.stats.method} plan does not drive the automaton to its accepting state"
        )
    return CheckReport(True, True, True)


def _plan(
    world: World,
    data: Task,
    start: int,
    start_cell: tuple[int, int, int],
    settings: SolverSettings,
    stats: PlanStats,
    options: PlanOptions,
) -> PlanResult:
    from apmdp.env.actions import ACTIONS

    slip = options.slip
    q_init = data.q_after(start)
    if q_init == data.accepting:
        stats.already_satisfied = True
        return PlanResult(
            PlanStatus.SOLVED,
            [start_cell],
            [],
            [q_init],
            data,
            stats,
            policy={} if slip > 0 else None,
            expected_steps=0.0 if settings.objective == Objective.STEPS else None,
        )
    if q_init == data.rejecting:
        stats.note = (
            "the automaton rejects after reading the start cell: no plan can satisfy the task"
        )
        return PlanResult(PlanStatus.INFEASIBLE, [start_cell], [], [q_init], data, stats)
    solver = Solver(settings, stats)
    built: list[MDP] = []

    def world_mdp() -> MDP:
        """The level-0 MDP, built (or taken from the world's cache) only when needed.

        AP-MDP on a deterministic world never needs it unless it falls back to P-MDP, and
        at 10^8 cells it is gigabytes.
        """
        if not built:
            t0 = time.perf_counter()
            built.append(world.to_mdp(slip))
            stats.add_time("build", time.perf_counter() - t0)
        return built[0]

    found: ApmdpPlan | ProductPlan | SlipperyPlan | None = None
    policy = None
    expected: float | None = None
    if options.method is Method.PMDP:
        found = plan_pmdp(world_mdp(), data, start, solver, stats)
    elif _semi_mdp(options):
        stats.note = SEMI_MDP_NOTE
        found = _plan_slippery(world, data, start, slip, stats, options)  # None: says why
        if found is not None and stats.levels_used.get("2"):
            stats.note = FLOOR_OPTIONS_NOTE
        elif found is not None and not stats.levels_used.get("1"):
            stats.note = EXACT_EDGES_NOTE
    if found is None and options.method is not Method.PMDP:
        rule = LevelRule.LEVEL0 if _semi_mdp(options) else options.effective_level_rule
        if slip > 0:
            stats.note = "slippery world: every AP-MDP sub-problem solved at level 0"
        found = plan_apmdp(
            world,
            data,
            start,
            solver,
            stats,
            level_rule=rule,
            landmarks=options.landmarks,
            max_paths=options.max_paths,
            world_mdp=world_mdp() if slip > 0 else None,
            refine=options.refine,
        )
        if found is None:
            stats.fallbacks.append("no automaton path succeeded: P-MDP on the whole task")
            found = plan_pmdp(world_mdp(), data, start, solver, stats)
    if found is None:
        status = _failure_status(world_mdp(), data, start, settings)
        if status is PlanStatus.INFEASIBLE and slip > 0:
            stats.note = "no policy can complete the task from the start, however it slips"
        elif status is PlanStatus.INFEASIBLE:
            stats.note = "no plan exists from the start"
        else:
            stats.note = (
                "a plan exists but the solver's budget (sweep cap or plan step cap) "
                "stopped before one was found"
            )
        return PlanResult(status, [start_cell], [], [q_init], data, stats)
    if isinstance(found, ApmdpPlan | SlipperyPlan):
        policy = found.policy
    elif slip > 0:
        policy = {}
        for q in np.unique(found.product_q):
            sel = found.product_q == q
            row = np.full(world_mdp().n_states, -1, dtype=np.int8)
            row[found.product_cell[sel]] = found.policy[sel]
            row.setflags(write=False)
            policy[int(q)] = row
    if settings.objective == Objective.STEPS:
        if isinstance(found, SlipperyPlan):
            pass  # the semi-MDPs' estimate; the exact evaluation reports the policy's value
        elif hasattr(found, "expected"):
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
        data,
        stats,
        policy=policy,
        expected_steps=expected,
    )


#: ``stats.note`` of a plan whose edges were solved as semi-MDPs.
SEMI_MDP_NOTE = "slippery world: AP-MDP's edges solved as semi-MDPs over room options (level 1)"
#: ``stats.note`` of a semi-MDP plan some of whose edges kept a floor abstract.
FLOOR_OPTIONS_NOTE = (
    "slippery world: AP-MDP's edges solved as semi-MDPs over room and floor options "
    "(levels 1 and 2)"
)
#: ``stats.note`` of a semi-MDP plan none of whose edges kept a room abstract.
EXACT_EDGES_NOTE = (
    "slippery world: AP-MDP's edges solved on their cells, every room expanded (level 0)"
)


def _semi_mdp(options: PlanOptions) -> bool:
    """Whether AP-MDP solves the edges as semi-MDPs over room options (slippery, steps)."""
    return (
        options.slip > 0
        and options.method is Method.APMDP
        and options.level_rule is LevelRule.SEMANTIC
        and options.objective is Objective.STEPS
    )


def _plan_slippery(
    world: World, task: Task, start: int, slip: float, stats: PlanStats, options: PlanOptions
) -> SlipperyPlan | None:
    """AP-MDP's semi-MDP planner (:func:`apmdp.plan.slippery.plan_slippery`), timed."""
    ctx = context_of(world)
    built_before = ctx.build_seconds
    letter = ctx.cell_letters(task.propositions)
    guards = edge_guards_of(ctx, ctx.edges(letter, task.delta), task, letter)
    found = plan_slippery(
        ctx,
        world,
        task,
        start,
        slip,
        stats,
        guards=guards,
        letters=letter,
        max_paths=options.max_paths,
    )
    built = ctx.build_seconds - built_before
    if built > 0:
        stats.add_time("build", built)
    return found


def _failure_status(world_mdp: MDP, data: Task, start: int, settings: SolverSettings) -> PlanStatus:
    """Infeasible when no plan exists at all; budget when one exists but was missed.

    Decided by an exact P-MDP solve (lexicographic ``steps``, plan cap: the product's size)
    whose counts are not added to the call's stats: infeasible only when the start's
    maximal probability of completing the task is 0 (in a slippery world a policy that
    completes it with a smaller probability than 1 is still a plan).
    """
    probe = PlanStats(method="pmdp", objective="steps")
    solver = Solver(SolverSettings("steps"), probe)
    exact = plan_pmdp(world_mdp, data, start, solver, probe)
    if exact is not None or solver.last_start_probability > 0:
        return PlanStatus.BUDGET
    return PlanStatus.INFEASIBLE
