"""A benchmark run: tasks, executors, rows saved as they finish, summary and figures.

Files in the output folder (all written atomically):

- ``run.json``: the settings, written first; a resumed run must match them.
- ``tasks.json``: the generated tasks (with their optimal plan lengths).
- ``tasks.csv``: one row per task and method, rewritten after every finished task, so an
  interrupted run keeps every finished row (``--resume`` then runs only the rest). A
  resumed run drops a torn last line (one without its end of line, which this writer never
  leaves) with a warning on stderr and runs its task again; any other damage to
  ``tasks.csv`` or ``run.json`` is an error naming the file and the line.
- ``.apmdp-bench.lock``: held (``fcntl.flock``) while a run writes into the folder; a
  second run on the same folder is refused at once instead of redoing the same work.
- ``summary.json``, ``summary.md``: see :mod:`apmdp.bench.summary`.
- ``cdf_time.png``, ``cdf_backups.png``, ``cdf_ratios.png`` and, in a slippery run,
  ``slip_gap.png``: see :mod:`apmdp.bench.figures`.

A slippery run (``slip > 0``) records ``slip`` in ``run.json`` (a run without the key
has slip 0: a resumed run must have the same), writes the
:data:`~apmdp.bench.files.SLIP_COLUMNS` after the usual columns of ``tasks.csv``, and
its summary has a ``slip`` section; with slip 0 the files are those of a deterministic
run.
"""

from __future__ import annotations

import os
import platform
import resource
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apmdp._messages import quote
from apmdp.bench.executors import Execution, execute
from apmdp.bench.files import (
    ROW_COLUMNS,
    SLIP_COLUMNS,
    ordered,
    output_folder,
    read_json,
    read_rows_torn,
    run_lock,
    write_json_atomic,
    write_rows,
    write_text_atomic,
)
from apmdp.bench.summary import summarize, summary_markdown
from apmdp.bench.tasks import LEVELS, TEMPLATE_SETS, TaskSet, generate_tasks
from apmdp.errors import InvalidArgumentError

__all__ = ["DEFAULT_METHODS", "RESUME_KEYS", "BenchRun", "run_benchmark"]

#: The methods a run compares by default (P-MDP is the baseline).
DEFAULT_METHODS = ("apmdp", "apmdp-level0", "pmdp")
#: Settings a resumed run must share with the run it continues.
RESUME_KEYS = (
    "world",
    "n_tasks",
    "seed",
    "objective",
    "methods",
    "templates",
    "levels",
    "plan_options",
    "repeat",
    "slip",
)
#: The value of a setting missing from a ``run.json`` (written before the setting existed,
#: or left out when it has this value).
_SETTING_DEFAULTS: dict[str, Any] = {"slip": 0.0}


@dataclass
class BenchRun:
    """What a run produced.

    Attributes:
        out_dir: the output folder.
        rows: the rows of ``tasks.csv``.
        summary: the content of ``summary.json``.
        figures: the PNGs written (empty with ``figures=False``).
    """

    out_dir: Path
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    figures: list[Path]


def _progress(total: int, initial: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm  # type: ignore[import-untyped]

    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="task",
        disable=not enabled or not sys.stderr.isatty(),
        file=sys.stderr,
    )


def _peak_rss_mb() -> dict[str, float]:
    scale = 1.0 if sys.platform == "darwin" else 1024.0  # Linux reports KiB, macOS bytes
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale / 1e6
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * scale / 1e6
    return {"self": round(own, 1), "children_max": round(kids, 1)}


def _source_version() -> str | None:
    """The apmdp version and, in a git checkout, the commit (``+dirty`` with local edits)."""
    import subprocess

    import apmdp

    here = Path(apmdp.__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return str(apmdp.__version__)
    if head.returncode != 0:
        return str(apmdp.__version__)
    mark = "+dirty" if dirty.stdout.strip() else ""
    return f"{apmdp.__version__} ({head.stdout.strip()}{mark})"


def _setting(settings: Mapping[str, Any], key: str) -> Any:
    return settings.get(key, _SETTING_DEFAULTS.get(key))


def _columns(settings: Mapping[str, Any]) -> tuple[str, ...]:
    """The columns of the run's ``tasks.csv``."""
    return ROW_COLUMNS + SLIP_COLUMNS if _setting(settings, "slip") > 0 else ROW_COLUMNS


def _finish(
    out: Path,
    rows: list[dict[str, Any]],
    methods: Sequence[str],
    settings: Mapping[str, Any],
    figures: bool,
) -> BenchRun:
    settings = {**settings, "peak_rss_mb": _peak_rss_mb()}
    summary = summarize(rows, methods=methods, settings=settings)
    write_json_atomic(out / "summary.json", summary)
    write_text_atomic(out / "summary.md", summary_markdown(summary))
    drawn: list[Path] = []
    if figures and rows:
        from apmdp.bench.figures import plot_run, plot_slip

        slip = _setting(settings, "slip")
        title = (
            f"{settings['world']}: {summary['n_tasks']} tasks, objective "
            f"{settings['objective']}, levels {settings['levels']}, seed {settings['seed']}"
            + (f", slip {slip:g}" if slip > 0 else "")
        )
        drawn = plot_run(rows, methods, out, title=title)
        if slip > 0:
            drawn.append(plot_slip(rows, methods, out, title=title))
    return BenchRun(out, rows, summary, drawn)


def run_benchmark(
    world: Any,
    out_dir: str | os.PathLike[str],
    *,
    n_tasks: int = 100,
    seed: int | np.random.Generator | None = 0,
    methods: Sequence[str] = DEFAULT_METHODS,
    objective: str = "steps",
    templates: str = "paper",
    levels: Sequence[int] = LEVELS,
    jobs: int = 1,
    executor: str = "processes",
    address: str | None = None,
    plan_options: Mapping[str, Any] | None = None,
    world_spec: str | None = None,
    resume: bool = False,
    progress: bool = True,
    figures: bool = True,
    repeat: int = 1,
    taskset: TaskSet | None = None,
    slip: float | None = None,
) -> BenchRun:
    """Generate tasks, plan each with every method, and write the run's files.

    Args:
        world: the world.
        out_dir: the output folder (created).
        n_tasks: the number of random tasks.
        seed: the task generator's seed (an int, a Generator or ``None``).
        methods: the planners; P-MDP (``"pmdp"``) is the baseline of the comparisons.
        objective: ``"steps"`` or ``"paper"``, the same for all methods.
        templates: ``"paper"`` (five templates) or ``"reference"`` (three).
        levels: proposition levels (``(1, 2)``: the paper's high-level variant).
        jobs: parallel workers.
        executor: ``"processes"`` or ``"ray"``.
        address: an existing Ray cluster's address (``executor="ray"``).
        plan_options: further keyword options of :func:`apmdp.plan`, the same for every
            method (e.g. ``{"level_rule": "syntactic", "landmarks": False}``).
        world_spec: the spec the world came from (recorded; lets workers rebuild it).
        resume: continue the run already in ``out_dir`` (same settings), running only the
            tasks it lacks. Without it an ``out_dir`` holding a run is refused.
        progress: show a progress bar (only on a terminal).
        figures: draw the PNG figures.
        repeat: plan every task this many times per method and keep the fastest time
            (timings of millisecond tasks on a busy machine are noisy).
        taskset: tasks generated beforehand for this world with these ``n_tasks``, ``seed``,
            ``templates`` and ``levels`` (e.g. shared by several runs); default: generated.
        slip: the slip probability every method plans with, in ``[0, 2/3)`` as
            :func:`apmdp.plan` takes it (``None``: the world's own). The tasks are the
            same as without it (drawn on the deterministic world). With ``slip > 0`` each
            row records the policy's exact ``expected_steps`` and ``success_probability``
            and its ``gap`` to P-MDP's optimum, the summary gains a ``slip`` section (see
            :func:`~apmdp.bench.summary.summarize`) and the figures ``slip_gap.png``.

    Returns:
        The :class:`BenchRun`. On ``KeyboardInterrupt`` the finished rows, an incomplete
        summary and the figures are written before the interrupt propagates.

    Raises:
        InvalidArgumentError: a bad option (a slip that is not a number in ``[0, 2/3)``,
            named), an unknown method, or a folder holding another run (or, with
            ``resume``, a run with other settings, a slip among them, or a damaged
            ``run.json`` or ``tasks.csv``).
        OutputFileError: ``out_dir`` is not a folder, or another run holds its lock.
    """
    from apmdp.plan import METHODS
    from apmdp.plan.options import PlanOptions

    # the planner's own check of a slip (a number in [0, 2/3)), before anything is drawn
    slip_value = PlanOptions.of(slip=world.slip if slip is None else slip).slip
    methods = tuple(methods)
    if not methods or any(m not in METHODS for m in methods) or len(set(methods)) != len(methods):
        raise InvalidArgumentError(
            f"methods is {quote(list(methods))}, expected distinct names from {', '.join(METHODS)}"
        )
    if templates not in TEMPLATE_SETS:
        raise InvalidArgumentError(
            f"templates is {quote(templates)}, expected one of {', '.join(TEMPLATE_SETS)}"
        )
    options = dict(plan_options or {})
    out = output_folder(out_dir)  # before the tasks are drawn: a bad --out fails at once
    with run_lock(out):
        seed_value: Any = seed if isinstance(seed, int | None) else "generator"
        t_gen = time.perf_counter()
        if taskset is None:
            taskset = generate_tasks(world, n_tasks, seed=seed, templates=templates, levels=levels)
        elif len(taskset.tasks) != n_tasks:
            raise InvalidArgumentError(
                f"taskset has {len(taskset.tasks)} tasks but n_tasks is {n_tasks}"
            )
        gen_seconds = time.perf_counter() - t_gen
        settings: dict[str, Any] = {
            "world": world.name if world_spec is None else world_spec,
            "world_name": world.name,
            "cells": int(world.n_cells),
            "n_tasks": n_tasks,
            "seed": seed_value,
            "objective": objective,
            "methods": list(methods),
            "templates_name": templates,
            "templates": list(taskset.templates),
            "levels": list(taskset.levels),
            "plan_options": options,
            "jobs": jobs,
            "executor": executor,
            "repeat": repeat,
            "generation_seconds": round(gen_seconds, 3),
            "rejected_draws": {
                "satisfied_at_start": taskset.rejected_satisfied,
                "infeasible": taskset.rejected_infeasible,
            },
            "time_metric": (
                "stats.seconds total minus the independent plan check"
                + (" and the exact evaluation (seconds_evaluate)" if slip_value > 0 else "")
                + "; fastest of `repeat`; task alphabet precomputed, method order rotated "
                "per task"
            ),
            "backup_metric": "stats.backups (Bellman updates of one state); paper count beside",
            "apmdp": _source_version(),
            "python": platform.python_version(),
            "machine": f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPUs",
        }
        if slip_value > 0:  # absent: slip 0, the files of a deterministic run
            settings["slip"] = slip_value
        how = Execution(
            methods, objective, options, jobs, executor, address, world_spec, repeat, slip_value
        )
        return _run_locked(
            world, out, taskset, settings, how, resume=resume, progress=progress, figures=figures
        )


def _resume_rows(
    out: Path, settings: Mapping[str, Any], methods: Sequence[str], resume: bool
) -> list[dict[str, Any]]:
    """The finished rows of the run already in ``out`` (none for a fresh folder)."""
    run_json, tasks_csv = out / "run.json", out / "tasks.csv"
    if not (tasks_csv.exists() or run_json.exists()):
        return []
    if not resume:
        raise InvalidArgumentError(
            f"output folder {quote(out)} already holds a run: pass resume (--resume) "
            "to continue it, or choose another folder"
        )
    if run_json.exists():
        old = read_json(run_json, "run settings")
        if not isinstance(old, dict):
            raise InvalidArgumentError(
                f"cannot resume {quote(out)}: run.json holds a {type(old).__name__}, "
                "not the run's settings"
            )
        diff = [k for k in RESUME_KEYS if _setting(old, k) != _setting(settings, k)]
        if diff:
            detail = ", ".join(
                f"{k}: {quote(_setting(old, k))} vs {quote(_setting(settings, k))}" for k in diff
            )
            raise InvalidArgumentError(
                f"cannot resume {quote(out)}: settings differ in {', '.join(diff)} ({detail})"
            )
    if not tasks_csv.exists():
        return []
    rows, torn = read_rows_torn(tasks_csv, columns=_columns(settings))
    if torn is not None:
        print(
            f"apmdp bench: warning: {quote(tasks_csv)} line {torn} is torn (cut before its "
            "end of line): dropped; its task runs again",
            file=sys.stderr,
        )
    latest = {(int(r["task"]), str(r["method"])): r for r in rows if r["method"] in methods}
    return list(latest.values())


def _run_locked(
    world: Any,
    out: Path,
    taskset: TaskSet,
    settings: dict[str, Any],
    how: Execution,
    *,
    resume: bool,
    progress: bool,
    figures: bool,
) -> BenchRun:
    methods = how.methods
    columns = _columns(settings)
    rows = _resume_rows(out, settings, methods, resume)
    write_json_atomic(out / "run.json", settings)
    write_json_atomic(out / "tasks.json", taskset.to_json())
    indices = {t.index for t in taskset.tasks}
    done_methods: dict[int, set[str]] = {}
    for r in rows:
        done_methods.setdefault(int(r["task"]), set()).add(str(r["method"]))
    done = {i for i, ms in done_methods.items() if ms >= set(methods) and i in indices}
    rows = ordered((r for r in rows if int(r["task"]) in done), methods)
    todo = [t for t in taskset.tasks if t.index not in done]
    bar = _progress(len(taskset.tasks), len(done), progress, f"bench {settings['world']}")
    try:
        results = execute(world, todo, how)
        for _, task_rows in results:
            rows.extend(task_rows)
            rows = ordered(rows, methods)
            write_rows(out / "tasks.csv", rows, columns)
            bar.update(1)
    except KeyboardInterrupt:
        bar.close()
        write_rows(out / "tasks.csv", rows, columns)
        _finish(out, rows, methods, settings, figures)
        raise
    bar.close()
    write_rows(out / "tasks.csv", rows, columns)
    return _finish(out, rows, methods, settings, figures)
