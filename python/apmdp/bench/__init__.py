"""Benchmarks: the paper's random-task experiments, the reference replay, big worlds.

- :func:`generate_tasks`: the paper's templates and proposition sampling, with a seed.
- :func:`run_benchmark`: AP-MDP, AP-MDP level 0 and P-MDP on the same tasks, rows saved
  as they finish, ``summary.json`` / ``summary.md`` and the paper's figures as PNG; with
  ``slip=P`` on the slippery world, each policy's exact expected steps, success
  probability and gap to P-MDP's optimum beside them.
- :func:`replay_reference`: the reference's 105 tasks, our lengths and backups beside theirs.
- :func:`run_scaling`: time and peak memory against world size (a subprocess per size and
  planner), a table and a log-log plot.

The command line is ``apmdp bench`` (:mod:`apmdp.bench.cli`).
"""

from __future__ import annotations

from apmdp.bench.feasibility import Feasibility, feasibility
from apmdp.bench.reference import replay_reference
from apmdp.bench.run import DEFAULT_METHODS, BenchRun, run_benchmark
from apmdp.bench.scaling import run_scaling
from apmdp.bench.tasks import (
    HIGH_LEVELS,
    LEVELS,
    PAPER_TEMPLATES,
    REFERENCE_TEMPLATES,
    BenchTask,
    Proposition,
    TaskSet,
    generate_tasks,
)
from apmdp.bench.worldspec import load_world

__all__ = [
    "DEFAULT_METHODS",
    "HIGH_LEVELS",
    "LEVELS",
    "PAPER_TEMPLATES",
    "REFERENCE_TEMPLATES",
    "BenchRun",
    "BenchTask",
    "Feasibility",
    "Proposition",
    "TaskSet",
    "feasibility",
    "generate_tasks",
    "load_world",
    "replay_reference",
    "run_benchmark",
    "run_scaling",
]
