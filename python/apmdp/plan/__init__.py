"""Planners for LTL tasks on hierarchical worlds: P-MDP (flat product) and AP-MDP.

``apmdp.plan(world, task, method=...)`` is the entry point: this package is callable, so
``apmdp.plan(...)`` and ``apmdp.plan.plan(...)`` are the same function, while
``apmdp.plan.check``, ``apmdp.plan.PlanResult``, ... stay reachable as attributes. With
``check_plan=True`` (the default) every solved plan it returns has passed an independent
check, reported in ``result.check``: the plan starts at the requested start, its moves
replay by the rule of ``World.step``, and the formula holds on its stutter trace
(:func:`check`). A plan from an automaton state (``start_state=q``: for what is left of
the task there) and a task given as an automaton without a formula are checked by the
replay and by running the task's automaton (from ``q``) on the plan's letters to its
accepting state instead. With ``check_plan=False`` nothing is checked and
``result.check`` is ``None``.

A :class:`Task` (``apmdp.task(world, text)``) is a task built once for a world: plan it
many times, or from an automaton state (``plan(world, task, start=..., start_state=q)``).
The options are the str enums of :mod:`apmdp.plan.options`, validated once into a
:class:`PlanOptions`.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from apmdp.plan.api import METHODS, plan
from apmdp.plan.check import CheckReport, check
from apmdp.plan.options import LevelRule, Method, Objective, PlanOptions, Refine
from apmdp.plan.result import Optimum, PathOutcome, PlanResult, PlanStats, PlanStatus
from apmdp.plan.task import Task, build_task

__all__ = [
    "METHODS",
    "CheckReport",
    "LevelRule",
    "Method",
    "Objective",
    "Optimum",
    "PathOutcome",
    "PlanOptions",
    "PlanResult",
    "PlanStats",
    "PlanStatus",
    "Refine",
    "Task",
    "build_task",
    "check",
    "plan",
]


class _CallablePackage(types.ModuleType):
    """The package's module type: calling the package calls :func:`plan`."""

    def __call__(self, *args: Any, **kwargs: Any) -> PlanResult:
        return plan(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
