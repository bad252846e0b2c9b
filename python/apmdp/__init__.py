"""apmdp: planning with state abstractions for LTL task specifications.

The public API is re-exported here; ``apmdp._core`` (the Rust extension) is private.
"""

from __future__ import annotations

from apmdp import errors, ltl, plan, worlds
from apmdp._core import __version__
from apmdp.env.world import World
from apmdp.mdp import MDP
from apmdp.plan import PlanResult, PlanStatus
from apmdp.plan.task import Task
from apmdp.plan.task import build_task as task
from apmdp.product import Product, build_product
from apmdp.solve import Objective, Plan, SolveResult, SolveStatus, extract_plan, solve

__all__ = [
    "MDP",
    "Objective",
    "Plan",
    "PlanResult",
    "PlanStatus",
    "Product",
    "SolveResult",
    "SolveStatus",
    "Task",
    "World",
    "__version__",
    "build_product",
    "errors",
    "extract_plan",
    "ltl",
    "plan",
    "solve",
    "task",
    "worlds",
]
