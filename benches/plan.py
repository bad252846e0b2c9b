"""End-to-end planner benchmarks on E2 (ratios measured in one run).

1. Both planners end to end (parse, automaton, solve, plan, check; the first call per task
   and the best of ``--repeat``) against Storm solving
   the same task: the world's PRISM export plus the planning automaton as a monitor
   module, ``Rmin=? [F "done"]``, timed over parse + build + check. Storm's minimum
   expected steps must equal P-MDP's plan length. Target: >= 10x faster (median).
2. AP-MDP against P-MDP on random E2 tasks (the paper's protocol: its five templates with
   random cells, rooms and floors; the same solver settings for both methods): how many
   tasks AP-MDP solves with fewer backups and in less time (targets: 90 and 86 of 100),
   and the same on rooms/floors-only tasks (target: 100/100 both).

Usage: ``python benches/plan.py [--tasks 100] [--storm-tasks 10] [--objective paper]
[--refine hop] [--seed 0] [--json out.json]``. Times are the best of ``--repeat`` runs per
task, wall clock around ``apmdp.plan`` (translation and check included for both methods).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import apmdp
from apmdp import worlds
from apmdp._fileio import atomic_write_text
from apmdp.bench.tasks import draw_propositions
from apmdp.env.prism import mask_expression
from apmdp.ltl import Formula, parse, prop, to_automaton

TEMPLATES = ("F a", "F (a & F b)", "F (a & F (b & F c))", "F a & F b", "!a U b")


_LEVEL_OF_KIND = {"cell": 0, "room": 1, "floor": 2}


def random_task(world: Any, rng: np.random.Generator, kinds: tuple[str, ...]) -> Formula:
    """A random instance of one of the paper's templates over ``kinds`` of propositions."""
    template = parse(TEMPLATES[int(rng.integers(len(TEMPLATES)))])
    levels = tuple(sorted({_LEVEL_OF_KIND[k] for k in kinds}))
    props = draw_propositions(world, sorted(template.propositions), levels, rng)
    return template.substitute({p.letter: prop(p.name) for p in props})


def best_of(repeat: int, fn: Any) -> tuple[float, Any]:
    """Run ``fn`` ``repeat`` times; the smallest wall time and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


# ---------------------------------------------------------------- Storm baseline


def monitor_program(world: Any, formula: Formula) -> str:
    """The world's PRISM export with the planning automaton as a synchronised monitor.

    ``q`` is the automaton state before reading the current cell; every action reads the
    current cell's letter (``q' = delta(q, L(s))``), and ``"done"`` holds where reading
    the current cell accepts, so ``Rmin=? [F "done"]`` is the fewest moves to a cell at
    which the task is complete (the product convention of DESIGN.md).
    """
    letters, letter_of_cell = world.letters(sorted(formula.propositions))
    aut = to_automaton(formula, letters)
    letter_expr = [mask_expression(np.asarray(letter_of_cell) == i) for i in range(len(letters))]
    lines = [world.to_prism(cell_labels=False), ""]
    lines += [f"formula letter_{i} = {e};" for i, e in enumerate(letter_expr)]
    lines += ["", "module monitor", f"  q : [0..{aut.n_states - 1}] init {aut.initial};"]
    for action in ("north", "south", "west", "east", "up", "down"):
        for q in range(aut.n_states):
            for i in range(len(letters)):
                lines.append(f"  [{action}] q={q} & letter_{i} -> (q'={int(aut.delta[q, i])});")
    lines.append("endmodule")
    done = [
        f"(q={q} & letter_{i})"
        for q in range(aut.n_states)
        for i in range(len(letters))
        if int(aut.delta[q, i]) == aut.accepting
    ]
    lines.append(f'label "done" = {" | ".join(done) or "false"};')
    return "\n".join(lines) + "\n"


def storm_steps(world: Any, formula: Formula, workdir: Path) -> tuple[float, float]:
    """Storm's ``Rmin=? [F "done"]`` for the task; returns (value, seconds)."""
    import stormpy

    t0 = time.perf_counter()
    path = workdir / "task.prism"
    path.write_text(monitor_program(world, formula))
    program = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties('Rmin=? [F "done"]', program)
    model = stormpy.build_model(program, props)
    result = stormpy.model_checking(model, props[0])
    value = float(result.get_value(model.initial_states[0]))
    return value, time.perf_counter() - t0


def bench_storm(world: Any, n: int, seed: int, repeat: int) -> dict[str, Any]:
    """Both planners end to end against Storm on ``n`` random feasible E2 tasks.

    Per task: the first call of each method (the methods' order alternates between tasks,
    so neither always meets the translator's subformula memos cold), then the best of
    ``repeat`` calls, then Storm once. Every call is ``apmdp.plan(world, text)``: parse,
    automaton over the world's letters, plan and the independent check.
    """
    rng = np.random.default_rng(seed)
    rows = []
    methods = ("apmdp", "pmdp")
    with tempfile.TemporaryDirectory() as tmp:
        while len(rows) < n:
            f = random_task(world, rng, ("cell", "room", "floor"))
            text = str(f)
            order = methods if len(rows) % 2 == 0 else methods[::-1]
            first: dict[str, float] = {}
            results: dict[str, Any] = {}
            for m in order:
                first[m], results[m] = best_of(
                    1, lambda m=m, text=text: apmdp.plan(world, text, method=m)
                )
            res = results["pmdp"]
            if res.status != "solved" or res.length == 0:
                continue
            best = {
                m: best_of(repeat, lambda m=m, text=text: apmdp.plan(world, text, method=m))[0]
                for m in methods
            }
            value, t_storm = storm_steps(world, f, Path(tmp))
            if abs(value - res.length) > 1e-6:
                raise SystemExit(f"Storm says {value} steps for {f}, P-MDP {res.length}")
            if results["apmdp"].length != res.length:
                raise SystemExit(
                    f"AP-MDP {results['apmdp'].length} steps for {f}, P-MDP {res.length}"
                )
            rows.append(
                {
                    "task": text,
                    "length": res.length,
                    "ours_s": best["pmdp"],
                    "apmdp_s": best["apmdp"],
                    "first_pmdp_s": first["pmdp"],
                    "first_apmdp_s": first["apmdp"],
                    "storm_s": t_storm,
                }
            )
            print(
                f"  {text:<52} len {res.length:>3}  AP-MDP {best['apmdp'] * 1e3:6.2f} ms "
                f"(first {first['apmdp'] * 1e3:6.2f})  P-MDP {best['pmdp'] * 1e3:6.2f} ms "
                f"(first {first['pmdp'] * 1e3:6.2f})  Storm {t_storm * 1e3:8.1f} ms"
            )
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0] if k.endswith("_s")}
    ratios = [r["storm_s"] / r["ours_s"] for r in rows]
    return {
        "rows": rows,
        "median_seconds": med,
        "median_speedup": statistics.median(ratios),
        "min_speedup": min(ratios),
        "median_speedup_apmdp": statistics.median(r["storm_s"] / r["apmdp_s"] for r in rows),
    }


# ---------------------------------------------------------------- AP-MDP vs P-MDP


def bench_ap_vs_p(
    world: Any,
    n: int,
    seed: int,
    repeat: int,
    objective: str,
    kinds: tuple[str, ...],
    refine: str = "hop",
) -> dict[str, Any]:
    """AP-MDP against P-MDP on ``n`` random tasks that have a plan of at least one move."""
    rng = np.random.default_rng(seed)
    rows = []
    skipped = {"infeasible": 0, "already satisfied": 0, "P-MDP budget, AP-MDP solved": 0}
    while len(rows) < n:
        f = random_task(world, rng, kinds)
        t_p, p = best_of(
            repeat, lambda f=f: apmdp.plan(world, f, method="pmdp", objective=objective)
        )
        t_a, a = best_of(
            repeat,
            lambda f=f: apmdp.plan(world, f, method="apmdp", objective=objective, refine=refine),
        )
        if p.status == "infeasible":
            assert a.status == "infeasible", (str(f), a.status)
            skipped["infeasible"] += 1
            continue
        if p.length == 0:
            skipped["already satisfied"] += 1
            continue
        if p.status == "budget" and a.status == "solved":
            # With the paper's 50-sweep cap P-MDP finds no plan for long tasks, while
            # AP-MDP's small sub-problems converge. Counted apart, not as AP-MDP wins.
            skipped["P-MDP budget, AP-MDP solved"] += 1
            continue
        assert p.status == a.status == "solved", (str(f), p.status, a.status)
        rows.append(
            {
                "task": str(f),
                "length_ap": a.length,
                "length_p": p.length,
                "backups_ap": a.stats.backups_paper,
                "backups_p": p.stats.backups_paper,
                "updates_ap": a.stats.backups,
                "updates_p": p.stats.backups,
                "time_ap": t_a,
                "time_p": t_p,
                "fallbacks": len(a.stats.fallbacks),
            }
        )
    fewer = sum(r["backups_ap"] < r["backups_p"] for r in rows)
    fewer_updates = sum(r["updates_ap"] < r["updates_p"] for r in rows)
    faster = sum(r["time_ap"] < r["time_p"] for r in rows)
    return {
        "rows": rows,
        "tasks": len(rows),
        "skipped": skipped,
        "fewer_backups": fewer,
        "fewer_updates": fewer_updates,
        "less_time": faster,
        "median_backup_ratio": statistics.median(r["backups_ap"] / r["backups_p"] for r in rows),
        "median_time_ratio": statistics.median(r["time_ap"] / r["time_p"] for r in rows),
        "longer_plans": sum(r["length_ap"] > r["length_p"] for r in rows),
        "with_fallback": sum(r["fallbacks"] > 0 for r in rows),
    }


def _summary(name: str, s: dict[str, Any]) -> str:
    skipped = ", ".join(f"{v} {k}" for k, v in s["skipped"].items())
    return (
        f"{name}: {s['tasks']} tasks (not counted: {skipped}) | AP-MDP fewer backups (paper "
        f"count) in {s['fewer_backups']}, fewer single updates in {s['fewer_updates']}, less "
        f"time in {s['less_time']} | median AP/P backups {s['median_backup_ratio']:.3f}, time "
        f"{s['median_time_ratio']:.3f} | AP plan longer in {s['longer_plans']}, fallbacks in "
        f"{s['with_fallback']}"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks and print the ratios."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", type=int, default=100)
    ap.add_argument("--storm-tasks", type=int, default=10)
    ap.add_argument("--objective", default="paper", choices=["paper", "steps"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--refine", default="hop", choices=["hop", "corridor"])
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    world = worlds.get("e2")
    apmdp.plan(world, "F (room_3 & F floor_2)", method="apmdp")  # warm the caches
    apmdp.plan(world, "F (room_3 & F floor_2)", method="pmdp")
    out: dict[str, Any] = {"objective": args.objective}
    if args.storm_tasks > 0:
        try:
            import stormpy  # noqa: F401
        except ImportError:
            print("stormpy is not installed: skipping the Storm comparison")
        else:
            print(f"P-MDP end to end vs Storm (monitor + Rmin), {args.storm_tasks} E2 tasks:")
            out["storm"] = bench_storm(world, args.storm_tasks, args.seed, args.repeat)
            st = out["storm"]
            med = st["median_seconds"]
            print(
                f"P-MDP vs Storm: median {st['median_speedup']:.1f}x faster "
                f"(min {st['min_speedup']:.1f}x; target >= 10x); AP-MDP vs Storm: median "
                f"{st['median_speedup_apmdp']:.1f}x faster"
            )
            print(
                "median ms end to end (apmdp.plan on the text, check included): AP-MDP "
                f"{med['apmdp_s'] * 1e3:.3f} best of {args.repeat}, "
                f"{med['first_apmdp_s'] * 1e3:.3f} first call; P-MDP {med['ours_s'] * 1e3:.3f} / "
                f"{med['first_pmdp_s'] * 1e3:.3f}; Storm {med['storm_s'] * 1e3:.1f}"
            )
    if args.tasks > 0:
        print(
            f"AP-MDP (refine={args.refine!r}) vs P-MDP, objective {args.objective!r}, "
            f"{args.tasks} random E2 tasks ..."
        )
        kinds = ("cell", "room", "floor")
        mixed = bench_ap_vs_p(
            world, args.tasks, args.seed + 1, args.repeat, args.objective, kinds, args.refine
        )
        high = bench_ap_vs_p(
            world, args.tasks, args.seed + 2, args.repeat, args.objective, kinds[1:], args.refine
        )
        out["mixed"], out["rooms_floors"] = mixed, high
        print(_summary("all kinds   ", mixed) + "  (targets: 90 backups, 86 time)")
        print(_summary("rooms/floors", high) + "  (targets: 100 and 100)")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
