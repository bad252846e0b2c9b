"""``apmdp bench``: random-task runs, the reference replay and scaling runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from apmdp._messages import quote
from apmdp.cli_plan import slip_probability
from apmdp.errors import InvalidArgumentError

__all__ = ["register_bench"]


def _methods(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


def _rows(text: str | None) -> list[int] | None:
    """Parse ``"0-10,20"`` into row numbers."""
    if text is None:
        return None
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            elif part:
                out.append(int(part))
        except ValueError:
            raise InvalidArgumentError(f"--rows: bad range {quote(part)} (e.g. 0-10,20)") from None
    return out


def _plan_options(args: argparse.Namespace) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    if args.level_rule is not None:
        opts["level_rule"] = args.level_rule
    if args.no_landmarks:
        opts["landmarks"] = False
    if args.max_paths is not None:
        opts["max_paths"] = args.max_paths
    return opts


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{quote(text)} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{quote(text)} is not a positive integer")
    return v


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.slip is not None and (args.reference is not None or args.scaling):
        which = "--reference" if args.reference is not None else "--scaling"
        raise InvalidArgumentError(
            f"--slip {args.slip:g} applies to a random-task run only: {which} runs "
            "deterministic worlds (leave --slip out, or run without it)"
        )
    levels = (1, 2) if args.high_level else (0, 1, 2)
    options = _plan_options(args)
    progress = not args.quiet
    if args.reference is not None:
        from apmdp.bench.reference import replay_reference

        result = replay_reference(
            args.reference,
            args.out,
            objective=args.objective or "paper",
            rows=_rows(args.rows),
            plan_options=options,
            progress=progress,
        )
        s = result["summary"]
        f = s["first_100_e1"]
        print(
            f"reference replay: {s['n_rows']} rows; equal lengths AP-MDP "
            f"{s['equal_length_apmdp']}, AP-MDP level 0 {s['equal_length_apmdp-level0']}, "
            f"P-MDP {s['equal_length_pmdp']}; first-100 E1 median AP/P backups "
            f"{f['median_ratio_paper_ours']} (reference {f['median_ratio_ref']})"
        )
        if args.out is not None:
            print(f"-> {Path(args.out) / 'reference.md'}")
        return 0
    if args.out is None:
        raise InvalidArgumentError("--out DIR is needed (the run's files go there)")
    # what a scaling run and a benchmark run take alike
    shared: dict[str, Any] = {
        "n_tasks": args.tasks,
        "seed": args.seed,
        "objective": args.objective or "steps",
        "templates": args.templates,
        "levels": levels,
        "plan_options": options,
        "resume": args.resume,
        "progress": progress,
        "repeat": args.repeat,
    }
    if args.scaling:
        from apmdp.bench.scaling import run_scaling, scaling_markdown

        result = run_scaling(
            args.scaling,
            args.out,
            methods=_methods(args.methods or "apmdp,pmdp"),
            timeout_s=args.timeout,
            memory_limit_mb=args.memory_limit,
            **shared,
        )
        print(scaling_markdown(result))
        return 0
    from apmdp.bench.run import DEFAULT_METHODS, run_benchmark
    from apmdp.bench.worldspec import load_world

    world = load_world(args.world)
    try:
        run = run_benchmark(
            world,
            args.out,
            methods=_methods(args.methods) if args.methods else DEFAULT_METHODS,
            jobs=args.jobs,
            executor=args.executor,
            address=args.address,
            world_spec=args.world,
            figures=not args.no_figures,
            slip=args.slip,
            **shared,
        )
    except KeyboardInterrupt:
        print(
            f"interrupted: finished rows kept in {Path(args.out) / 'tasks.csv'}; "
            "rerun with --resume to continue",
            file=sys.stderr,
        )
        return 130
    s = run.summary
    paper = s.get("paper") or {}
    print(
        f"{s['settings']['world']}: {s['n_tasks']} tasks; AP-MDP faster than P-MDP in "
        f"{s['faster']}, fewer backups in {s['fewer_backups']}"
        + (f" (paper: {paper['faster']}/{paper['fewer_backups']} of 100)" if paper else "")
    )
    from apmdp.bench.summary import slip_lines

    for line in slip_lines(s):
        print(line)
    print(f"-> {Path(args.out) / 'summary.md'}")
    return 0


def register_bench(sub: Any) -> None:
    """Register ``apmdp bench`` on ``sub``, the subparsers of the ``apmdp`` parser."""
    from apmdp.cli_plan import add_command
    from apmdp.plan.options import PUBLIC_LEVEL_RULES, Objective

    p = add_command(
        sub,
        "bench",
        "benchmarks: the paper's random tasks, the reference replay, big worlds",
        "Run AP-MDP, AP-MDP level 0 and P-MDP on the same random tasks (the paper's "
        "protocol) and write tasks.csv, summary.json, summary.md and figures; or replay "
        "the reference's results file (--reference); or measure time and memory against "
        "world size (--scaling).",
    )
    p.add_argument(
        "--world",
        default="e2",
        help="e1, e2, drone, grid:RXxRYxF:S[:shaft|stairs|open] or a world file (default e2)",
    )
    p.add_argument("--tasks", type=_positive, default=100, help="number of tasks (default 100)")
    p.add_argument(
        "--slip",
        type=slip_probability,
        help="slip probability in [0, 2/3) every method plans with (default: the world's); "
        "records each policy's exact expected steps, success probability and gap to P-MDP",
    )
    p.add_argument("--seed", type=int, default=0, help="task seed (default 0)")
    p.add_argument(
        "--objective",
        choices=[o.value for o in Objective],
        help="default steps (paper for --reference)",
    )
    p.add_argument("--methods", help="comma-separated (default apmdp,apmdp-level0,pmdp)")
    p.add_argument(
        "--templates",
        choices=["paper", "reference"],
        default="paper",
        help="the paper's five templates or the reference's three",
    )
    p.add_argument("--high-level", action="store_true", help="propositions at levels 1 and 2 only")
    p.add_argument("--out", type=Path, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--jobs", type=_positive, default=1, help="parallel workers (default 1)")
    p.add_argument("--executor", choices=["processes", "ray"], default="processes")
    p.add_argument("--address", help="Ray cluster address (with --executor ray)")
    p.add_argument(
        "--repeat", type=_positive, default=1, help="plan each task N times, keep the fastest"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--level-rule", choices=[r.value for r in PUBLIC_LEVEL_RULES], help="AP-MDP level rule"
    )
    p.add_argument("--no-landmarks", action="store_true", help="no landmark abstraction")
    p.add_argument("--max-paths", type=_positive, help="AP-MDP's automaton path bound")
    p.add_argument("--reference", type=Path, help="replay the reference's results CSV")
    p.add_argument("--rows", help="with --reference: rows to replay, e.g. 0-10,20")
    p.add_argument(
        "--scaling", nargs="+", metavar="WORLD", help="scaling run over these world specs"
    )
    p.add_argument("--timeout", type=float, help="with --scaling: seconds per child process")
    p.add_argument(
        "--memory-limit",
        type=_positive,
        help="with --scaling: resident MB per child (killed past it)",
    )
    p.set_defaults(func=_cmd_bench)
