"""Planners for LTL tasks on hierarchical worlds: P-MDP (flat product) and AP-MDP.

``apmdp.plan(world, task, method=...)`` is the entry point: this package is callable, so
``apmdp.plan(...)`` and ``apmdp.plan.plan(...)`` are the same function, while
``apmdp.plan.check``, ``apmdp.plan.PlanResult``, ... stay reachable as attributes. Every
plan it returns has passed :func:`check`, an independent replay of the moves with the
formula evaluated on the stutter trace; its report is ``result.check``.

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
from apmdp.plan.result import PathOutcome, PlanResult, PlanStats, PlanStatus
from apmdp.plan.task import Task, build_task

__all__ = [
    "METHODS",
    "CheckReport",
    "LevelRule",
    "Method",
    "Objective",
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
