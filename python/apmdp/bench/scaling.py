"""How time and memory grow with the world: one subprocess per world size and planner.

The tasks of each world are generated once, in this process (``DIR/<world>/tasks.json``);
then each (world, method) pair runs in a fresh Python process (``python -m
apmdp.bench.scaling --child ...``) that builds the world, records its resident memory,
reads the tasks, plans the first task once and times it apart (the first call, with the
planner's one-off builds: the successor table, the block graphs, ...), then runs an
ordinary benchmark (:func:`apmdp.bench.run.run_benchmark`) with that one method into
``DIR/<world>/<method>/``. The process' peak resident set size (``VmHWM``, or
``getrusage`` without ``/proc``) is then the planner's peak memory with the world loaded;
the memory after building the world is reported beside it. Both planners get the same
tasks (same seed). A child that passes its time or resident-memory limit is killed; the
rows it finished are kept.

:data:`SIZES` are the documented world sizes, 10^5 to 10^8 cells. On worlds of more than
:data:`~apmdp.bench.tasks.EXACT_SEARCH_CELLS` cells the tasks are drawn with the
``"blocks"`` feasibility rule (an exact argument over rooms, no optimal length; see
:mod:`apmdp.bench.tasks`). A method may be skipped above a size (``max_cells``: P-MDP by
default above :data:`PMDP_MAX_CELLS`, where its product of the whole world with the
automaton needs more memory than the machines this was measured on have); the table says
so.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from apmdp.bench.files import output_folder, read_json, write_json_atomic, write_text_atomic
from apmdp.bench.tasks import LEVELS, generate_tasks, taskset_from_json
from apmdp.errors import InvalidArgumentError

__all__ = ["PMDP_MAX_CELLS", "SIZES", "run_scaling", "scaling_markdown"]

#: The documented world sizes: about 10^5, 10^6, 10^7 and 10^8 free cells.
SIZES: dict[str, str] = {
    "1e5": "grid:5x5x10:20",
    "1e6": "grid:10x10x16:25",
    "1e7": "grid:20x20x10:50",
    "1e8": "grid:40x50x20:50",
}
#: P-MDP is skipped on worlds of more free cells than this unless ``max_cells`` says
#: otherwise (10^7 cells: about 3 GB for P-MDP; 10^8 cells would need tens of GB).
PMDP_MAX_CELLS = 30_000_000


def _rss_mb() -> float:
    """This process' peak resident memory in MB.

    ``VmHWM`` where there is a ``/proc`` (Linux): ``getrusage``'s ``ru_maxrss`` also counts
    the memory of the parent forked before this process' ``exec``.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024 / 1e6
    except (OSError, ValueError, IndexError):
        pass
    scale = 1.0 if sys.platform == "darwin" else 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale / 1e6


def _current_rss_mb() -> float | None:
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return None


def _slug(spec: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec).strip("_")


def _child(argv: Sequence[str]) -> int:
    from apmdp.bench.run import run_benchmark
    from apmdp.bench.worldspec import load_world

    p = argparse.ArgumentParser(prog="apmdp.bench.scaling --child")
    p.add_argument("--world", required=True)
    p.add_argument("--method", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--config", required=True, help="JSON: tasks, seed, objective, ...")
    p.add_argument("--tasks-file", type=Path, required=True, help="tasks.json of the world")
    a = p.parse_args(argv)
    cfg = json.loads(a.config)
    taskset = taskset_from_json(read_json(a.tasks_file, "tasks file"))
    t0 = time.perf_counter()
    world = load_world(a.world)
    if a.method == "pmdp":
        world.to_mdp()  # P-MDP's level-0 MDP, built once (AP-MDP builds what it needs)
    build_s = time.perf_counter() - t0
    info: dict[str, Any] = {
        "world": a.world,
        "method": a.method,
        "cells": int(world.n_cells),
        "build_seconds": build_s,
        "rss_after_world_mb": _current_rss_mb(),
        "peak_rss_after_world_mb": _rss_mb(),
    }
    output_folder(a.out)
    write_json_atomic(a.out / "child.json", info)
    if taskset.tasks:  # the first call, with the planner's one-off builds, timed apart
        import apmdp.plan

        t1 = time.perf_counter()
        first = apmdp.plan.plan(
            world,
            taskset.tasks[0].formula,
            method=a.method,
            objective=str(cfg["objective"]),
            **(cfg.get("plan_options") or {}),
        )
        info["first_call_seconds"] = time.perf_counter() - t1
        info["first_call_status"] = str(first.status)
        info["rss_after_first_call_mb"] = _current_rss_mb()
        del first
        write_json_atomic(a.out / "child.json", info)
    run = run_benchmark(
        world,
        a.out,
        n_tasks=int(cfg["tasks"]),
        seed=int(cfg["seed"]),
        methods=[a.method],
        objective=str(cfg["objective"]),
        templates=str(cfg["templates"]),
        levels=tuple(cfg["levels"]),
        plan_options=cfg.get("plan_options") or {},
        world_spec=a.world,
        resume=bool(cfg.get("resume", False)),
        progress=False,
        figures=False,
        taskset=taskset,
        repeat=int(cfg.get("repeat", 1)),
    )
    info["peak_rss_mb"] = _rss_mb()
    info["tasks_done"] = run.summary["n_tasks"]
    write_json_atomic(a.out / "child.json", info)
    return 0


def _generate(spec: str, path: Path, cfg: Mapping[str, Any]) -> float:
    """Generate a world's tasks once (feasibility included); return the seconds."""
    from apmdp.bench.worldspec import load_world

    t0 = time.perf_counter()
    world = load_world(spec)
    taskset = generate_tasks(
        world,
        int(cfg["tasks"]),
        seed=int(cfg["seed"]),
        templates=str(cfg["templates"]),
        levels=tuple(cfg["levels"]),
    )
    data = taskset.to_json() | {"cells": int(world.n_cells)}
    write_json_atomic(path, data)
    return time.perf_counter() - t0


def _rss_of(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1000.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _watch(
    cmd: list[str], timeout_s: float | None, memory_limit_mb: int | None
) -> tuple[int | None, str | None, str, float]:
    """Run a child; kill it past its time or resident-memory limit.

    Returns:
        ``(exit status or None when killed, "timeout" | "memory" | None, last stderr line,
        the largest resident memory seen by polling in MB)``.
    """
    import tempfile

    with tempfile.TemporaryFile(mode="w+") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, text=True)
        start = time.perf_counter()
        why: str | None = None
        seen = 0.0
        while proc.poll() is None:
            rss = _rss_of(proc.pid) or 0.0
            seen = max(seen, rss)
            if timeout_s is not None and time.perf_counter() - start > timeout_s:
                why = "timeout"
            elif memory_limit_mb is not None and rss > memory_limit_mb:
                why = "memory"
            if why is not None:
                proc.kill()
                proc.wait()
                break
            time.sleep(0.2)
        err.seek(0)
        lines = err.read().strip().splitlines()
    return (None if why else proc.returncode), why, (lines[-1] if lines else ""), seen


def _collect(out: Path, spec: str, method: str, elapsed: float, rc: int | None) -> dict[str, Any]:
    from apmdp.bench.files import read_rows

    info: dict[str, Any] = {}
    if (out / "child.json").exists():
        info = read_json(out / "child.json", "child report")
    rows = read_rows(out / "tasks.csv") if (out / "tasks.csv").exists() else []
    solved = [r for r in rows if r["status"] == "solved"]
    secs = sorted(float(r["seconds"]) for r in solved)
    backups = sorted(int(r["backups"]) for r in solved)

    def med(xs: list[Any]) -> Any:
        return xs[len(xs) // 2] if len(xs) % 2 else (xs[len(xs) // 2 - 1] + xs[len(xs) // 2]) / 2

    return {
        "world": spec,
        "method": method,
        "cells": info.get("cells"),
        "tasks_done": len(rows),
        "solved": len(solved),
        "statuses": sorted({str(r["status"]) for r in rows}),
        "median_seconds": med(secs) if secs else None,
        "max_seconds": secs[-1] if secs else None,
        "total_seconds": sum(secs),
        "median_backups": med(backups) if backups else None,
        "build_seconds": info.get("build_seconds"),
        "first_call_seconds": info.get("first_call_seconds"),
        "rss_after_world_mb": info.get("rss_after_world_mb"),
        "peak_rss_mb": info.get("peak_rss_mb") or info.get("peak_rss_after_world_mb"),
        "wall_seconds": elapsed,
        "exit": rc,
        "rows": rows,
    }


def run_scaling(
    specs: Sequence[str],
    out_dir: str | os.PathLike[str],
    *,
    methods: Sequence[str] = ("apmdp", "pmdp"),
    n_tasks: int = 10,
    seed: int = 0,
    objective: str = "steps",
    templates: str = "paper",
    levels: Sequence[int] = LEVELS,
    plan_options: Mapping[str, Any] | None = None,
    timeout_s: float | None = None,
    memory_limit_mb: int | None = None,
    resume: bool = False,
    progress: bool = True,
    max_cells: Mapping[str, int | None] | None = None,
    repeat: int = 1,
) -> dict[str, Any]:
    """Measure every method on every world size, each in its own process.

    Args:
        specs: world specs (``"grid:10x10x16:25"``, ...; see
            :func:`~apmdp.bench.worldspec.load_world`).
        out_dir: the output folder: ``scaling.json``, ``scaling.md``, ``scaling.png`` and a
            run folder per world and method.
        methods: the planners.
        n_tasks: tasks per world (the same tasks for every method).
        seed: the task seed.
        objective: the planners' objective.
        templates: ``"paper"`` or ``"reference"``.
        levels: proposition levels.
        plan_options: further :func:`apmdp.plan` options.
        timeout_s: wall-clock limit per child process (``None``: none).
        memory_limit_mb: resident-memory limit per child process in MB (``None``: none),
            polled every 0.2 s; a child past it is killed (``memory_limit_hit``) and the
            rows it finished are kept.
        resume: continue the runs already in ``out_dir``.
        progress: print a line per finished child on stderr.
        max_cells: per method, the largest world (free cells) it runs on; larger ones get
            a "skipped" row. Default ``{"pmdp": PMDP_MAX_CELLS}``; ``None`` for a method:
            no limit.
        repeat: plan every task this many times per method, keeping the fastest time
            (the first call of a child, with its one-off builds, is reported beside it).

    Returns:
        ``{"table": [...], "settings": {...}}`` (also in ``scaling.json``).

    Raises:
        InvalidArgumentError: no specs, or a bad option.
    """
    from apmdp.bench.worldspec import GRID_SPEC

    specs = list(specs)
    if not specs:
        raise InvalidArgumentError("scaling needs at least one world spec")
    for s in specs:
        if not isinstance(s, str) or not (GRID_SPEC.match(s) or Path(s).suffix or s.isalnum()):
            raise InvalidArgumentError(f"bad world spec {s!r}")
    caps: dict[str, int | None] = {"pmdp": PMDP_MAX_CELLS}
    caps.update(max_cells or {})
    for m, cap in caps.items():
        if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int) or cap < 1):
            raise InvalidArgumentError(f"max_cells[{m!r}] is {cap!r}, expected a positive int")
    out = output_folder(out_dir)
    cfg = {
        "tasks": n_tasks,
        "seed": seed,
        "objective": objective,
        "templates": templates,
        "levels": list(levels),
        "plan_options": dict(plan_options or {}),
        "resume": resume,
        "memory_limit_mb": memory_limit_mb,
        "repeat": int(repeat),
    }
    table = []
    for spec in specs:
        tasks_file = output_folder(out / _slug(spec)) / "tasks.json"
        gen_seconds: float | None = None
        if not tasks_file.exists():
            gen_seconds = _generate(spec, tasks_file, cfg)
        tasks_data = read_json(tasks_file, "tasks file")
        cells, rule = tasks_data.get("cells"), str(tasks_data.get("feasibility", "exact"))
        for method in methods:
            cap = caps.get(method)
            if cap is not None and cells is not None and int(cells) > cap:
                row = _skipped(spec, method, int(cells), cap, gen_seconds)
                table.append(row | {"feasibility": rule})
                continue
            child_out = out / _slug(spec) / method
            cmd = [sys.executable, "-m", "apmdp.bench.scaling", "--child"]
            cmd += ["--world", spec, "--method", method, "--out", str(child_out)]
            cmd += ["--config", json.dumps(cfg), "--tasks-file", str(tasks_file)]
            t0 = time.perf_counter()
            rc, why, err, seen = _watch(cmd, timeout_s, memory_limit_mb)
            if why is None and rc != 0:
                print(f"scaling: {spec} {method} exited {rc}: {err}", file=sys.stderr)
            entry = _collect(child_out, spec, method, time.perf_counter() - t0, rc)
            entry["timed_out"] = why == "timeout"
            entry["memory_limit_hit"] = why == "memory"
            entry["error"] = err if rc != 0 else None
            entry["peak_rss_polled_mb"] = round(seen, 1)
            if why is not None:  # killed: the child could not report its own peak
                entry["peak_rss_mb"] = max(entry["peak_rss_mb"] or 0.0, seen)
            entry["generation_seconds"] = gen_seconds
            entry["feasibility"] = rule
            table.append(entry)
            if progress:
                print(
                    f"scaling: {spec} {method}: {entry['solved']}/{n_tasks} solved, median "
                    f"{entry['median_seconds']} s, peak {entry['peak_rss_mb']} MB",
                    file=sys.stderr,
                )
            partial = {"table": [_public(e) for e in table], "settings": cfg | {"specs": specs}}
            write_json_atomic(out / "scaling.json", partial)
    result: dict[str, Any] = {
        "table": [_public(e) for e in table],
        "settings": cfg | {"specs": specs},
    }
    result["comparisons"] = _comparisons(table)
    write_json_atomic(out / "scaling.json", result)
    write_text_atomic(out / "scaling.md", scaling_markdown(result))
    from apmdp.bench.figures import plot_scaling

    plot_scaling(
        result["table"],
        out / "scaling.png",
        title=f"{n_tasks} tasks per world, objective {objective}, seed {seed}",
    )
    return result


def _skipped(
    spec: str, method: str, cells: int, cap: int, gen_seconds: float | None
) -> dict[str, Any]:
    """The row of a method not run on a world over its size limit."""
    return {
        "world": spec,
        "method": method,
        "cells": cells,
        "tasks_done": 0,
        "solved": 0,
        "statuses": [],
        "median_seconds": None,
        "max_seconds": None,
        "total_seconds": 0.0,
        "median_backups": None,
        "build_seconds": None,
        "first_call_seconds": None,
        "rss_after_world_mb": None,
        "peak_rss_mb": None,
        "wall_seconds": 0.0,
        "exit": None,
        "rows": [],
        "timed_out": False,
        "memory_limit_hit": False,
        "error": None,
        "peak_rss_polled_mb": None,
        "generation_seconds": gen_seconds,
        "skipped": f"skipped: {cells:,} cells, over its limit of {cap:,}",
    }


def _public(e: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in e.items() if k != "rows"}


def _comparisons(table: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    by_spec: dict[str, dict[str, Mapping[str, Any]]] = {}
    for e in table:
        by_spec.setdefault(str(e["world"]), {})[str(e["method"])] = e
    for spec, ms in by_spec.items():
        if "apmdp" not in ms or "pmdp" not in ms:
            continue
        a = {int(r["task"]): r for r in ms["apmdp"]["rows"] if r["status"] == "solved"}
        p = {int(r["task"]): r for r in ms["pmdp"]["rows"] if r["status"] == "solved"}
        both = sorted(set(a) & set(p))
        out[spec] = {
            "n": len(both),
            "faster": sum(a[i]["seconds"] < p[i]["seconds"] for i in both),
            "fewer_backups": sum(a[i]["backups"] < p[i]["backups"] for i in both),
        }
    return out


def scaling_markdown(result: Mapping[str, Any]) -> str:
    """The scaling table as Markdown."""
    s = result["settings"]
    lines = [
        f"# Scaling: {s['tasks']} tasks per world, objective `{s['objective']}`, seed {s['seed']}",
        "",
        "| world | cells | method | solved | median s | max s | first call s | median backups "
        "| world build s | RSS after world MB | peak RSS MB | notes |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]

    def f(v: Any, d: int = 3) -> str:
        if v is None:
            return "-"
        return f"{v:.{d}f}" if isinstance(v, float) else f"{v:,}" if isinstance(v, int) else str(v)

    for e in result["table"]:
        if e.get("skipped"):
            note = str(e["skipped"])
        elif e.get("timed_out"):
            note = "timed out"
        elif e.get("memory_limit_hit"):
            note = f"killed at the memory limit ({s.get('memory_limit_mb')} MB)"
        else:
            note = "" if e["exit"] == 0 else f"exit {e['exit']}: {e.get('error') or ''}"
        if e.get("feasibility") == "blocks":
            note = "; ".join(x for x in (note, "tasks by the blocks rule") if x)
        lines.append(
            f"| `{e['world']}` | {f(e['cells'])} | {e['method']} | {e['solved']}/{s['tasks']} "
            f"| {f(e['median_seconds'])} | {f(e['max_seconds'])} "
            f"| {f(e.get('first_call_seconds'), 2)} | {f(e['median_backups'], 0)} "
            f"| {f(e['build_seconds'], 2)} | {f(e['rss_after_world_mb'], 0)} "
            f"| {f(e['peak_rss_mb'], 0)} | {note} |"
        )
    comps = result.get("comparisons") or {}
    if comps:
        lines += ["", "| world | both solved | AP-MDP faster | AP-MDP fewer backups |"]
        lines += ["|---|---:|---:|---:|"]
        for spec, c in comps.items():
            lines.append(f"| `{spec}` | {c['n']} | {c['faster']} | {c['fewer_backups']} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        raise SystemExit(_child(sys.argv[2:]))
    raise SystemExit("usage: python -m apmdp.bench.scaling --child ... (see apmdp bench)")
