"""Flying a task: plan, execute step by step, re-plan from where the drone is after a slip.

The task is built once (:func:`apmdp.task`) and its obligation is tracked on its planning
automaton: at cell ``c`` in automaton state ``q`` (the state after ``c`` was read), a move
to ``c'`` leaves ``q' = delta[q, letter(c')]``. A plan is made from ``(c, q)`` with the
nominal, slip-free model (``plan(world, task, start=c, start_state=q)``: a plan for what is
left of the task); when a move slips, the drone is somewhere the plan did not foresee and a
new plan is made from its ``(cell, state)``. A slip can also make the task impossible
(flying into a cell the task forbids: the automaton's rejecting state); the flight then
ends as ``violated``. Every flight that ends ``done`` is re-checked as a whole with
:func:`apmdp.plan.check` against the original formula.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from apmdp.env.world import World
from apmdp.errors import InvalidArgumentError, PlanCheckError, UnsupportedTaskError
from apmdp.plan import PlanResult, check, plan
from apmdp.plan.check import replay
from apmdp.plan.task import Task, TaskSpec
from apmdp.sim.drone import Move, SimulatedDrone

__all__ = ["Flight", "FlightStep", "fly"]

Cell = tuple[int, int, int]

#: How a flight can end.
OUTCOMES = ("done", "violated", "no_plan", "max_steps")


@dataclass(frozen=True)
class FlightStep:
    """One step of a flight.

    Attributes:
        move: What the drone was told and what it did.
        replanned: Length of the new plan made after this step (None if no re-plan).
    """

    move: Move
    replanned: int | None = None


@dataclass
class Flight:
    """A flown task.

    Attributes:
        formula: The task (Spot syntax).
        start: The start cell.
        steps: The executed steps, in order.
        plans: The length of every plan made (the first one, then each re-plan).
        outcome: ``done`` (task satisfied, checked), ``violated`` (a slip made the task
            impossible), ``no_plan`` (the planner found none, e.g. an infeasible task) or
            ``max_steps`` (the step budget ran out).
        reason: A readable explanation of the outcome.
        automaton_state: The task automaton's state at the end (its accepting state when
            done; ``None`` when no automaton was built).
        checked: Whether the flown trajectory passed the independent check.
    """

    formula: str
    start: Cell
    steps: list[FlightStep] = field(default_factory=list)
    plans: list[int] = field(default_factory=list)
    outcome: str = "no_plan"
    reason: str = ""
    automaton_state: int | None = None
    checked: bool = False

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
            "outcome": self.outcome,
            "reason": self.reason,
            "checked": self.checked,
            "automaton_state": self.automaton_state,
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
) -> Flight:
    """Fly a task on a simulated drone, re-planning after every slip.

    Args:
        world: The arena.
        task: LTL text, a formula or a :class:`~apmdp.plan.task.Task` for the world.
        slip: Probability that a move slips (see :mod:`apmdp.sim.drone`); default: the
            world's own.
        seed: Seed of the slips: ``int``, ``numpy.random.Generator`` or ``None``.
        start: The start cell (default: the world's).
        method: The planner (as :func:`apmdp.plan`).
        objective: The objective (as :func:`apmdp.plan`).
        max_steps: Step budget of the whole flight.

    Returns:
        The :class:`Flight`.

    Raises:
        ParseError: The task does not parse.
        UnknownPropositionError: The task names a place the world lacks.
        UnsupportedTaskError: The task is a recurrence the planners refuse.
        InvalidArgumentError: A bad slip, seed, method, objective or budget.
        PlanCheckError: A flight that reached ``done`` failed the independent check (a bug).
    """
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InvalidArgumentError(f"max_steps is {max_steps!r}; expected a positive int")
    drone = SimulatedDrone(world, slip=world.slip if slip is None else slip, seed=seed, start=start)

    def make_plan(spec: TaskSpec, cell: Cell, state: int | None) -> PlanResult:
        result = plan(
            world,
            spec,
            start=cell,
            start_state=state,
            method=method,
            objective=objective,
            slip=0.0,
        )
        if result.status == "unsupported":
            raise UnsupportedTaskError(result.stats.note)
        return result

    # the first plan builds the Task (text and formulas are parsed and translated once)
    current = make_plan(task, drone.cell, None)
    flight = Flight(current.task_text, drone.cell)
    built = current.task
    if built is None:  # the automaton passed its budget
        flight.reason = f"{current.status}: {current.stats.note or 'no plan'}"
        return flight
    q = built.q_after(world.index_of(drone.cell))
    outcome = ""
    while not outcome:
        if not current.solved:
            outcome = "no_plan"
            flight.reason = f"{current.status}: {current.stats.note or 'no plan'}"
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
                flight.steps.append(FlightStep(move))
                what = "slipped" if move.slipped else "moved"
                outcome = "violated"
                flight.reason = (
                    f"the drone {what} {move.actual} from {move.before} to {move.after}; "
                    "the task can no longer be satisfied"
                )
                break
            if move.after != tuple(current.cells[i + 1]):
                current = make_plan(built, drone.cell, q)
                flight.steps.append(
                    FlightStep(move, len(current.actions) if current.solved else None)
                )
                replanned = True
                break
            flight.steps.append(FlightStep(move))
        if not outcome and not replanned:
            outcome, flight.reason = "done", "the plan was flown to its end"
    flight.outcome = outcome
    flight.automaton_state = q
    if flight.outcome == "done":
        flight.checked = _check_flight(world, built, flight)
    return flight


def _check_flight(world: World, task: Task, flight: Flight) -> bool:
    """The independent check of a ``done`` flight as a whole; a failure is a bug and raises.

    With a formula: :func:`apmdp.plan.check` (replay, formula on the trace); for an
    automaton without one: the replay and the automaton run to its accepting state.
    """
    trajectory = SimpleNamespace(cells=flight.cells, actions=flight.actions)
    if task.formula is not None:
        report = check(world, trajectory, task.formula)
        reason = report.reason
    else:
        reason = replay(world, trajectory)
        accepted = task.run([world.index_of(c) for c in flight.cells]) == task.accepting
        if not reason and not accepted:
            reason = "the trajectory does not drive the automaton to its accepting state"
    if reason:
        raise PlanCheckError(f"the flight of {task.text} failed the check: {reason}")
    return True
