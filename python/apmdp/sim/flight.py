"""Flying a task: plan, then execute step by step on the simulated drone.

The task is built once (:func:`apmdp.task`) and its obligation is tracked on its planning
automaton: at cell ``c`` in automaton state ``q`` (the state after ``c`` was read), a move
to ``c'`` leaves ``q' = delta[q, letter(c')]``. How the drone is told what to do:

- ``policy`` (``slip > 0``, the default there): one plan on the slippery model
  (``plan(world, task, slip=slip)``), whose policy over (cell, automaton state) is followed
  step by step: at ``(c, q)`` the drone is told ``policy[q][c]``, wherever a slip carried
  it. Nothing is re-planned. The flight carries the policy's exact success probability and
  expected steps (from the plan) beside what happened.
- ``replan`` (``slip > 0`` with ``replan=True``): a plan on the nominal, slip-free model
  from ``(c, q)`` (``plan(world, task, start=c, start_state=q, slip=0)``: a plan for what
  is left of the task); when a move slips off it, a new plan is made from where the drone
  is.
- ``plan`` (``slip == 0``): the slip-free plan is flown as planned.

A flight ends ``done`` (the accepting state reached), ``violated`` (a move, usually a slip,
sent the automaton to its rejecting state: the task can no longer be satisfied),
``no_plan`` (the planner found none), ``no_action`` (the policy has no action at the
(cell, state) reached) or ``max_steps`` (the step budget ran out, e.g. a policy that
loops). Every flight that ends ``done`` is re-checked as a whole with
:func:`apmdp.plan.check` against the original formula.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from apmdp.env.actions import ACTIONS
from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError, PlanCheckError, UnsupportedTaskError
from apmdp.plan import PlanResult, check, plan
from apmdp.plan.check import replay
from apmdp.plan.task import Task, TaskSpec
from apmdp.sim.drone import Move, SimulatedDrone

__all__ = ["MODES", "OUTCOMES", "Flight", "FlightStep", "fly", "fly_policy"]

Cell = tuple[int, int, int]

#: How a flight can end.
OUTCOMES = ("done", "violated", "no_plan", "no_action", "max_steps")

#: How the drone is told what to do (see the module docstring).
MODES = ("plan", "policy", "replan")


@dataclass(frozen=True)
class FlightStep:
    """One step of a flight.

    Attributes:
        move: What the drone was told and what it did.
        replanned: Length of the new plan made after this step (None if no re-plan).
        state: The task automaton's state after the move (``None`` when not tracked).
    """

    move: Move
    replanned: int | None = None
    state: int | None = None


@dataclass
class Flight:
    """A flown task.

    Attributes:
        formula: The task (Spot syntax).
        start: The start cell.
        steps: The executed steps, in order.
        plans: The length of every plan made (the first one, then each re-plan; a policy
            flight makes one plan, its most likely execution's length is recorded).
        outcome: ``done`` (task satisfied, checked), ``violated`` (a slip made the task
            impossible), ``no_plan`` (the planner found none, e.g. an infeasible task),
            ``no_action`` (the followed policy has no action at the cell and automaton
            state reached) or ``max_steps`` (the step budget ran out).
        reason: A readable explanation of the outcome.
        automaton_state: The task automaton's state at the end (its accepting state when
            done; ``None`` when no automaton was built).
        checked: Whether the flown trajectory passed the independent check.
        mode: ``policy`` (the slippery plan's policy followed, no re-plan), ``replan``
            (slip-free plans, re-planned after each slip) or ``plan`` (no slip: the plan
            flown as planned).
        success_probability: The exact probability that the followed policy completes the
            task (the plan's :attr:`~apmdp.plan.PlanResult.success_probability`); ``None``
            without a policy (``plan`` and ``replan`` flights) or without a plan.
        expected_steps: The plan's exact expected number of moves
            (:attr:`~apmdp.plan.PlanResult.expected_steps`: the policy's, ``None`` when it
            completes the task with probability below 1; without slip, the plan's length);
            ``None`` for ``replan`` flights (no one plan is followed) and without a plan.
    """

    formula: str
    start: Cell
    steps: list[FlightStep] = field(default_factory=list)
    plans: list[int] = field(default_factory=list)
    outcome: str = "no_plan"
    reason: str = ""
    automaton_state: int | None = None
    checked: bool = False
    mode: str = "plan"
    success_probability: float | None = None
    expected_steps: float | None = None

    @property
    def cells(self) -> list[Cell]:
        """The cells flown through, from the start."""
        return [self.start, *(s.move.after for s in self.steps)]

    @property
    def actions(self) -> list[str]:
        """The actions that actually happened."""
        return [s.move.actual for s in self.steps]

    @property
    def slips(self) -> int:
        """Number of steps that slipped."""
        return sum(1 for s in self.steps if s.move.slipped)

    @property
    def replans(self) -> int:
        """Number of re-plans."""
        return max(0, len(self.plans) - 1)

    def to_dict(self) -> dict[str, Any]:
        """The flight as JSON-compatible data."""
        return {
            "formula": self.formula,
            "start": list(self.start),
            "mode": self.mode,
            "outcome": self.outcome,
            "reason": self.reason,
            "checked": self.checked,
            "automaton_state": self.automaton_state,
            "success_probability": self.success_probability,
            "expected_steps": self.expected_steps,
            "slips": self.slips,
            "replans": self.replans,
            "plans": list(self.plans),
            "cells": [list(c) for c in self.cells],
            "steps": [
                {
                    "from": list(s.move.before),
                    "intended": s.move.intended,
                    "actual": s.move.actual,
                    "to": list(s.move.after),
                    "slipped": s.move.slipped,
                    "replanned": s.replanned,
                    "state": s.state,
                }
                for s in self.steps
            ],
        }


def fly(
    world: World,
    task: TaskSpec,
    *,
    slip: float | None = None,
    seed: int | np.random.Generator | None = None,
    start: Any = None,
    method: str = "apmdp",
    objective: str = "steps",
    max_steps: int = 1000,
    replan: bool = False,
) -> Flight:
    """Fly a task on a simulated drone.

    With ``slip > 0`` the task is planned once on the slippery model and the plan's policy
    is followed wherever the drone slips (no re-plan; :func:`fly_policy`); with
    ``replan=True`` the drone flies slip-free plans instead and re-plans after every slip.
    Without slip the plan is flown as planned.

    Args:
        world: The arena.
        task: LTL text, a formula or a :class:`~apmdp.plan.task.Task` for the world.
        slip: Probability that a move slips (see :mod:`apmdp.sim.drone`); default: the
            world's own.
        seed: Seed of the slips: ``int``, ``numpy.random.Generator`` or ``None``.
        start: The start cell (default: the world's).
        method: The planner (as :func:`apmdp.plan`).
        objective: The objective (as :func:`apmdp.plan`).
        max_steps: Step budget of the whole flight (it stops a policy that loops).
        replan: Re-plan on the slip-free model after each slip instead of following the
            slippery plan's policy.

    Returns:
        The :class:`Flight`.

    Raises:
        ParseError: The task does not parse.
        UnknownPropositionError: The task names a place the world lacks.
        UnsupportedTaskError: The task is a recurrence the planners refuse.
        InvalidArgumentError: A bad slip, seed, method, objective, budget or ``replan``.
        PlanCheckError: A flight that reached ``done`` failed the independent check (a bug).
    """
    _check_budget(max_steps)
    if not isinstance(replan, bool):
        raise InvalidArgumentError(f"replan is {replan!r}; expected True or False")
    drone = SimulatedDrone(world, slip=world.slip if slip is None else slip, seed=seed, start=start)

    def make_plan(spec: TaskSpec, cell: Cell, state: int | None, plan_slip: float) -> PlanResult:
        result = plan(
            world,
            spec,
            start=cell,
            start_state=state,
            method=method,
            objective=objective,
            slip=plan_slip,
        )
        if result.status == "unsupported":
            raise UnsupportedTaskError(result.stats.note)
        return result

    if drone.slip > 0 and not replan:
        return _follow(world, make_plan(task, drone.cell, None, drone.slip), drone, max_steps)

    # the first plan builds the Task (text and formulas are parsed and translated once)
    current = make_plan(task, drone.cell, None, 0.0)
    flight = Flight(current.task_text, drone.cell, mode="replan" if drone.slip > 0 else "plan")
    if flight.mode == "plan" and current.solved:
        flight.success_probability = current.success_probability
        flight.expected_steps = current.expected_steps
    built = current.task
    if built is None:  # the automaton passed its budget
        flight.reason = _no_plan_reason(current)
        return flight
    q = built.q_after(world.index_of(drone.cell))
    outcome = ""
    while not outcome:
        if not current.solved:
            outcome = "no_plan"
            flight.reason = _no_plan_reason(current)
            break
        flight.plans.append(len(current.actions))
        if not current.actions:
            outcome, flight.reason = "done", "the task is satisfied where the drone is"
            break
        replanned = False
        for i, action in enumerate(current.actions):
            if len(flight.steps) >= max_steps:
                outcome, flight.reason = "max_steps", f"the step budget ({max_steps}) ran out"
                break
            move = drone.move(action)
            q = built.q_after(world.index_of(move.after), q)
            # in the automaton's rejecting state, whatever comes next: the task is lost
            if q == built.rejecting:
                flight.steps.append(FlightStep(move, state=q))
                outcome, flight.reason = "violated", _violation(move)
                break
            if move.after != tuple(current.cells[i + 1]):
                current = make_plan(built, drone.cell, q, 0.0)
                flight.steps.append(
                    FlightStep(move, len(current.actions) if current.solved else None, q)
                )
                replanned = True
                break
            flight.steps.append(FlightStep(move, state=q))
        if not outcome and not replanned:
            outcome, flight.reason = "done", "the plan was flown to its end"
    return _finish(world, built, flight, outcome, q)


def fly_policy(
    world: World,
    result: PlanResult,
    *,
    slip: float | None = None,
    seed: int | np.random.Generator | None = None,
    max_steps: int = 1000,
) -> Flight:
    """Fly the policy of a slippery plan, from its start, without re-planning.

    At cell ``c`` in automaton state ``q`` (the state after ``c`` was read; the plan's
    first automaton state at its start) the drone is told ``result.policy[q][c]``; after
    the move to ``c'``, ``q' = delta[q, letter(c')]``. The flight ends ``done`` in the
    accepting state, ``violated`` in the rejecting one, ``no_action`` where the policy has
    none (``-1``, or no row for ``q``) and ``max_steps`` when the budget runs out.

    Args:
        world: The arena the result was planned in.
        result: A plan made with ``slip > 0`` (:func:`apmdp.plan`): its ``policy``, task,
            start and exact values are used. An unsolved result gives a ``no_plan`` flight.
        slip: The slip probability of the flight (default: the world's own). The flight's
            ``success_probability`` and ``expected_steps`` are the plan's, exact for the
            slip it was planned with.
        seed: Seed of the slips: ``int``, ``numpy.random.Generator`` or ``None``.
        max_steps: Step budget of the flight (it stops a policy that loops).

    Returns:
        The :class:`Flight` (mode ``policy``).

    Raises:
        InvalidArgumentError: A result that is no :class:`~apmdp.plan.PlanResult`, one
            planned for another world (other letters, or policy rows of another length), a
            solved one without a policy (planned without slip), a policy entry that is no
            action id, a bad slip, seed or budget.
        PlanCheckError: A flight that reached ``done`` failed the independent check (a bug).
    """
    _check_budget(max_steps)
    if not isinstance(result, PlanResult):
        raise InvalidArgumentError(f"result is {type(result).__name__}; expected a PlanResult")
    _check_planned_for(world, result)
    start = result.cells[0] if result.cells else None
    drone = SimulatedDrone(world, slip=world.slip if slip is None else slip, seed=seed, start=start)
    return _follow(world, result, drone, max_steps)


def _follow(world: World, result: PlanResult, drone: SimulatedDrone, max_steps: int) -> Flight:
    """Follow ``result``'s policy with ``drone`` (which stands at the plan's start)."""
    flight = Flight(result.task_text, drone.cell, mode="policy")
    task = result.task
    if not result.solved or task is None:
        flight.reason = _no_plan_reason(result)
        return flight
    policy = result.policy
    if policy is None:
        raise InvalidArgumentError(
            "the plan has no policy (it was made without slip); plan with slip > 0 to fly "
            "its policy"
        )
    flight.plans.append(len(result.actions))
    flight.success_probability = result.success_probability
    flight.expected_steps = result.expected_steps
    q = result.automaton_states[0]
    outcome = ""
    while not outcome:
        if q == task.accepting:
            outcome = "done"
            flight.reason = (
                "the policy completed the task"
                if flight.steps
                else "the task is satisfied where the drone is"
            )
        elif len(flight.steps) >= max_steps:
            outcome = "max_steps"
            flight.reason = f"the step budget ({max_steps}) ran out following the policy"
        else:
            action = _policy_action(policy, q, world.index_of(drone.cell))
            if action < 0:
                outcome = "no_action"
                flight.reason = (
                    f"the policy has no action at cell {drone.cell} in automaton state {q}"
                )
                break
            move = drone.move(action)
            q = task.q_after(world.index_of(move.after), q)
            flight.steps.append(FlightStep(move, state=q))
            if q == task.rejecting:
                outcome, flight.reason = "violated", _violation(move)
    return _finish(world, task, flight, outcome, q, result.automaton_states[0])


def _check_planned_for(world: World, result: PlanResult) -> None:
    """Refuse a result planned for another world: its cell indices would be ``world``'s.

    Raises:
        InvalidArgumentError: The result's task has other letters than ``world``'s cells
            (:meth:`~apmdp.plan.task.Task.for_world`), or a policy row has not one entry
            per free cell of ``world`` (both named).
    """
    if result.task is not None:
        result.task.for_world(world)
    for q, row in (result.policy or {}).items():
        if len(row) != world.n_cells:
            raise InvalidArgumentError(
                f"policy[{q}] has {len(row)} entries, expected one per free cell of "
                f"{world.name!r} ({world.n_cells}): the result was planned for another world"
            )


def _policy_action(policy: Mapping[int, Sequence[int] | np.ndarray], q: int, cell: int) -> int:
    """The action id ``policy[q][cell]``; -1 for none (-1 there, or no row for ``q``).

    Raises:
        InvalidArgumentError: An entry that is neither -1 nor an action id, naming it.
    """
    row = policy.get(q)
    if row is None:
        return -1
    value = row[cell]
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    action = int(value) if ok else -2
    if not -1 <= action < len(ACTIONS):
        raise InvalidArgumentError(
            f"policy[{q}][{cell}] is {value!r}; expected an action id 0..{len(ACTIONS) - 1} "
            "or -1 (none)"
        )
    return action


def _check_budget(max_steps: object) -> None:
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InvalidArgumentError(f"max_steps is {max_steps!r}; expected a positive int")


def _no_plan_reason(result: PlanResult) -> str:
    return f"{result.status}: {result.stats.note or 'no plan'}"


def _violation(move: Move) -> str:
    what = "slipped" if move.slipped else "moved"
    return (
        f"the drone {what} {move.actual} from {move.before} to {move.after}; "
        "the task can no longer be satisfied"
    )


def _finish(
    world: World, task: Task, flight: Flight, outcome: str, q: int, q_start: int | None = None
) -> Flight:
    """Record the outcome and the final state; check a ``done`` flight as a whole.

    ``q_start`` is the automaton state the flight started in (``None``: the task's own
    start at the start cell).
    """
    flight.outcome = outcome
    flight.automaton_state = q
    if outcome == "done":
        flight.checked = _check_flight(world, task, flight, q_start)
    return flight


def _check_flight(world: World, task: Task, flight: Flight, q_start: int | None) -> bool:
    """The independent check of a ``done`` flight as a whole; a failure is a bug and raises.

    With a formula, from the task's own start: :func:`apmdp.plan.check` (replay, formula on
    the trace); for an automaton without one, or from another start state (what led there
    is not in the trace): the replay and the automaton run to its accepting state.
    """
    trajectory = SimpleNamespace(cells=flight.cells, actions=flight.actions)
    first = task.q_after(world.index_of(flight.start))
    if task.formula is not None and q_start in (None, first):
        report = check(world, trajectory, task.formula)
        reason = report.reason
    else:
        reason = replay(world, trajectory)
        rest = [world.index_of(c) for c in flight.cells[1:]]
        accepted = task.run(rest, first if q_start is None else q_start) == task.accepting
        if not reason and not accepted:
            reason = "the trajectory does not drive the automaton to its accepting state"
    if reason:
        raise PlanCheckError(f"the flight of {task.text} failed the check: {reason}")
    return True
