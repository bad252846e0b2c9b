"""The task phases of ``apmdp.plan`` timed on a world's benchmark tasks: cold and warm.

Per task, in a fresh process that has seen none of the tasks: the parse, the world's
letters, the automaton translation (``to_automaton`` over the world's letters, with
minimisation), ``prepare_task`` (``apmdp.plan.task.build_task``: all three, what
``plan`` reports as ``automaton``) and
the independent check of the task's plan (``apmdp.plan.check``: replay and lasso
evaluation). *Cold* is the first call for that task in the process (the benchmark's
tasks are distinct, but propositions recur across tasks, as in ``apmdp bench``); *warm*
is the best of ``--repeat`` further calls (what ``apmdp bench --repeat 3`` reports as the
best of 3, with the caches filled by the first call). ``plan`` is ``apmdp.plan`` end to
end, automaton and check included, on the same tasks (for REV below only while its
Python code still runs on the current native module).

With ``--against REV`` the same measurement runs, in the same invocation, on the
``python/apmdp`` of git revision REV (the native module of the current install copied
beside it), and the table shows both with their ratio. Medians in milliseconds.

Usage: ``python benches/task_phases.py [--world e2] [--tasks 100] [--seed 7] [--repeat 3]
[--against REV [--repo DIR]] [--json OUT]``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("parse", "letters", "to_automaton", "prepare_task", "check", "plan")


def _clock(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return (time.perf_counter() - t0) * 1e3, out


def _best(repeat: int, fn: Callable[[], Any]) -> float:
    return min(_clock(fn)[0] for _ in range(repeat))


def measure(payload: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Cold and warm medians (ms) per phase, in this process (the child's work)."""
    import apmdp
    from apmdp.ltl import parse, to_automaton
    from apmdp.plan.check import check

    world = apmdp.worlds.get(payload["world"])
    world.check_propositions([])
    repeat = int(payload["repeat"])
    cold: dict[str, list[float]] = {p: [] for p in PHASES}
    warm: dict[str, list[float]] = {p: [] for p in PHASES}
    for text, (cells, actions) in zip(payload["texts"], payload["plans"], strict=True):
        plan = SimpleNamespace(cells=[tuple(c) for c in cells], actions=list(actions))
        ms, formula = _clock(lambda: parse(text))  # noqa: B023 - called at once
        cold["parse"].append(ms)
        props = sorted(formula.propositions)
        ms, (letters, _) = _clock(lambda: world.letters(props))  # noqa: B023
        cold["letters"].append(ms)
        cold["to_automaton"].append(_clock(lambda: to_automaton(formula, letters))[0])  # noqa: B023
        cold["check"].append(_clock(lambda: check(world, plan, formula))[0])  # noqa: B023
        warm["parse"].append(_best(repeat, lambda: parse(text)))  # noqa: B023
        warm["letters"].append(_best(repeat, lambda: world.letters(props)))  # noqa: B023
        warm["to_automaton"].append(_best(repeat, lambda: to_automaton(formula, letters)))  # noqa: B023
        warm["check"].append(_best(repeat, lambda: check(world, plan, formula)))  # noqa: B023
    return {
        "cold": {p: statistics.median(v) for p, v in cold.items() if v},
        "warm": {p: statistics.median(v) for p, v in warm.items() if v},
    }


def measure_call(payload: dict[str, Any], key: str) -> dict[str, dict[str, float]]:
    """``build_task`` or ``apmdp.plan`` (``key``): first call and best of the next ones."""
    import apmdp
    from apmdp.plan import plan as plan_task
    from apmdp.plan import task as task_module

    # build_task since issue 14 (prepare_task before, returning TaskData).
    prepare_task = getattr(task_module, "build_task", None) or task_module.prepare_task

    world = apmdp.worlds.get(payload["world"])
    world.check_propositions([])
    repeat = int(payload["repeat"])

    def call(text: str) -> object:
        return prepare_task(world, text) if key == "prepare_task" else plan_task(world, text)

    cold = [_clock(lambda: call(t))[0] for t in payload["texts"]]  # noqa: B023
    warm = [_best(repeat, lambda: call(t)) for t in payload["texts"]]  # noqa: B023
    return {"cold": {key: statistics.median(cold)}, "warm": {key: statistics.median(warm)}}


def _child(args: argparse.Namespace) -> int:
    payload = json.loads(Path(args.child).read_text())
    part = args.part
    print(json.dumps(measure(payload) if part == "phases" else measure_call(payload, part)))
    return 0


def _old_tree(repo: Path, rev: str, into: Path) -> Path:
    """``python/apmdp`` of ``rev`` under ``into``, with the installed native module."""
    import apmdp

    archive = subprocess.run(
        ["git", "-C", str(repo), "archive", rev, "python/apmdp"],
        check=True,
        capture_output=True,
    ).stdout
    tar_path = into / "old.tar"
    tar_path.write_bytes(archive)
    with tarfile.open(tar_path) as tar:
        tar.extractall(into, filter="data")
    here = Path(apmdp.__file__).parent
    for so in here.glob("_core*"):
        if so.suffix in (".so", ".pyd"):
            shutil.copy2(so, into / "python" / "apmdp" / so.name)
    return into / "python"


def _run(pythonpath: Path | None, payload_path: Path, part: str) -> dict[str, Any]:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    cmd = [sys.executable, __file__, "--child", str(payload_path), "--part", part]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr else "failed"}
    result: dict[str, Any] = json.loads(done.stdout)
    return result


def _payload(args: argparse.Namespace) -> dict[str, Any]:
    """The tasks (drawn as ``apmdp bench`` draws them) and a plan of each."""
    import apmdp
    from apmdp.bench.tasks import generate_tasks
    from apmdp.plan import plan as plan_task

    world = apmdp.worlds.get(args.world)
    tasks = generate_tasks(world, args.tasks, seed=args.seed)
    texts = [t.formula for t in tasks.tasks]
    plans = []
    for text in texts:
        r = plan_task(world, text, check_plan=False)
        plans.append(([list(c) for c in r.cells], list(r.actions)))
    return {"world": args.world, "repeat": args.repeat, "texts": texts, "plans": plans}


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--world", default="e2")
    ap.add_argument("--tasks", type=int, default=100)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=3, help="warm: best of this many calls")
    ap.add_argument("--against", metavar="REV", help="also time python/apmdp at git REV")
    ap.add_argument("--repo", type=Path, default=ROOT, help="the git checkout REV is in")
    ap.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--part", default="phases", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return _child(args)
    if args.tasks < 1 or args.repeat < 1:
        ap.error("--tasks and --repeat must be at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        payload_path = Path(tmp) / "payload.json"
        payload_path.write_text(json.dumps(_payload(args)))
        trees: dict[str, Path | None] = {"current": None}
        if args.against:
            trees[args.against] = _old_tree(args.repo, args.against, Path(tmp))
        results: dict[str, dict[str, Any]] = {}
        for name, path in trees.items():
            merged: dict[str, Any] = {"cold": {}, "warm": {}}
            for part in (_run(path, payload_path, k) for k in ("phases", "prepare_task", "plan")):
                if "error" in part:
                    merged.setdefault("errors", []).append(part["error"])
                    continue
                for k in ("cold", "warm"):
                    merged[k].update(part[k])
            results[name] = merged
    _print(results, args)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


def _print(results: dict[str, dict[str, Any]], args: argparse.Namespace) -> None:
    names = list(results)
    print(
        f"{args.world}, {args.tasks} tasks (seed {args.seed}), median ms; "
        f"warm = best of {args.repeat} after the first call"
    )
    head = f"{'phase':<14}" + "".join(f"{n + ' ' + k:>22}" for n in names for k in ("cold", "warm"))
    if len(names) == 2:
        head += f"{'ratio cold':>12}{'ratio warm':>12}"
    print(head)
    for p in PHASES:
        row = f"{p:<14}"
        for n in names:
            for k in ("cold", "warm"):
                v = results[n][k].get(p)
                row += f"{'-' if v is None else f'{v:.3f}':>22}"
        if len(names) == 2:
            for k in ("cold", "warm"):
                new, old = results[names[0]][k].get(p), results[names[1]][k].get(p)
                row += f"{'-' if not (new and old) else f'{old / new:.2f}x':>12}"
        print(row)
    for n in names:
        for e in results[n].get("errors", []):
            print(f"{n}: {e}")


if __name__ == "__main__":
    raise SystemExit(main())
