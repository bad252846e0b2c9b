"""Tables of a benchmark run: AP-MDP against P-MDP, medians, quantiles, the paper's figures."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from apmdp.plan.result import gap

__all__ = [
    "PAPER_FIGURES",
    "SUCCESS_TOLERANCE",
    "add_gaps",
    "by_task",
    "gap",
    "paper_figure",
    "slip_lines",
    "success_probability",
    "summarize",
    "summary_markdown",
]

#: The paper's figures: tasks (of 100) where AP-MDP beats P-MDP, (faster, fewer backups).
PAPER_FIGURES: dict[tuple[str, str], tuple[int, int]] = {
    ("e1", "all"): (72, 71),
    ("e2", "all"): (86, 89),
    ("e1", "high"): (95, 99),
    ("e2", "high"): (100, 100),
}
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
_METRICS = ("seconds", "backups", "backups_paper", "length")
#: A slippery run counts a method's success probability as below the baseline's when it
#: is lower by more than this (the issue's target: never below P-MDP's by more than 1e-9).
SUCCESS_TOLERANCE = 1e-9


def add_gaps(rows: Sequence[dict[str, Any]], baseline: str = "pmdp") -> None:
    """Set every row's ``gap`` (:func:`gap`) to the baseline's row of the same task.

    Args:
        rows: one task's rows, one per method (changed in place); without a baseline
            row every ``gap`` is ``None``.
        baseline: the method whose expected steps are the optimum.
    """
    base = next((r for r in rows if r["method"] == baseline), None)
    optimum = None if base is None or base["status"] != "solved" else base["expected_steps"]
    for r in rows:
        e = r.get("expected_steps") if r["status"] == "solved" else None
        r["gap"] = gap(e, optimum)


def success_probability(row: Mapping[str, Any]) -> float | None:
    """A row's probability of completing its task: 0 without a policy (not solved).

    ``None`` for a solved row that has none (a deterministic run's rows).
    """
    if row["status"] != "solved":
        return 0.0
    p = row.get("success_probability")
    return None if p is None else float(p)


def paper_figure(world: str, levels: Sequence[int]) -> dict[str, int] | None:
    """The paper's (faster, fewer backups) figure for a world and level set, if it has one."""
    variant = "high" if tuple(sorted(levels)) == (1, 2) else "all"
    if tuple(sorted(levels)) not in ((0, 1, 2), (1, 2)):
        return None
    fig = PAPER_FIGURES.get((world.lower(), variant))
    return None if fig is None else {"faster": fig[0], "fewer_backups": fig[1], "of": 100}


def _quantiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    qs = np.quantile(np.asarray(values, dtype=float), QUANTILES)
    return {f"q{int(q * 100)}": float(v) for q, v in zip(QUANTILES, qs, strict=True)}


def by_task(rows: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, Mapping[str, Any]]]:
    """The rows grouped by task index, then by method."""
    out: dict[int, dict[str, Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(int(r["task"]), {})[str(r["method"])] = r
    return out


def _compare(pairs: list[tuple[Mapping[str, Any], Mapping[str, Any]]]) -> dict[str, Any]:
    """How often ``a`` beats ``b`` over task pairs where both solved."""
    both = [(a, b) for a, b in pairs if a["status"] == "solved" and b["status"] == "solved"]
    out: dict[str, Any] = {
        "n": len(both),
        "faster": sum(a["seconds"] < b["seconds"] for a, b in both),
        "fewer_backups": sum(a["backups"] < b["backups"] for a, b in both),
        "fewer_backups_paper": sum(a["backups_paper"] < b["backups_paper"] for a, b in both),
        "longer_plan": sum(a["length"] > b["length"] for a, b in both),
    }
    for key in ("seconds", "backups", "backups_paper"):
        ratios = [a[key] / b[key] for a, b in both if b[key]]
        out[f"ratio_{key}"] = _quantiles(ratios)
    return out


def summarize(
    rows: Sequence[Mapping[str, Any]],
    *,
    methods: Sequence[str],
    settings: Mapping[str, Any],
    baseline: str = "pmdp",
) -> dict[str, Any]:
    """Summarise a run's rows.

    Args:
        rows: the rows of ``tasks.csv`` (one per task and method).
        methods: the methods of the run.
        settings: the run's settings (copied into the summary).
        baseline: the method the others are compared with.

    Returns:
        JSON-compatible data: ``n_tasks``, ``faster`` and ``fewer_backups`` (tasks where
        AP-MDP beats the baseline), ``medians`` and ``quantiles`` per method, ``status``
        counts per method, comparisons of every method with the baseline overall, per
        template and per lowest proposition level, the paper's figure and ``settings``.
        With ``settings["slip"] > 0`` (a slippery run; the key is absent otherwise) also
        ``slip``: the slip, the baseline, :data:`SUCCESS_TOLERANCE` and per method
        ``median_seconds``, ``median_seconds_evaluate``, ``median_expected_steps``,
        ``success_1`` (tasks whose policy completes with probability 1) and
        ``min_success_probability``; for the other methods also ``gap`` (the rows' gaps to
        the baseline: ``n``, ``median``, ``worst``, ``worst_task``, ``quantiles``),
        ``success_below_baseline`` (tasks whose success probability is below the
        baseline's by more than the tolerance, a method without a policy counting 0:
        ``count``, ``where_baseline_1``, ``tasks``) and ``faster`` (tasks it plans faster
        than the baseline, both solved).
    """
    tasks = by_task(rows)
    complete = {i: m for i, m in tasks.items() if all(x in m for x in methods)}
    per_method: dict[str, Any] = {}
    medians: dict[str, Any] = {}
    for method in methods:
        rs = [m[method] for m in complete.values()]
        solved = [r for r in rs if r["status"] == "solved"]
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[str(r["status"])] = statuses.get(str(r["status"]), 0) + 1
        per_method[method] = {
            "status": statuses,
            "quantiles": {k: _quantiles([float(r[k]) for r in solved]) for k in _METRICS},
            "suboptimal": sum(
                r["optimal_length"] is not None and r["length"] > r["optimal_length"]
                for r in solved
            ),
            "fallbacks": sum(int(r.get("fallbacks") or 0) > 0 for r in solved),
        }
        medians[method] = {
            k: (None if q is None else q["q50"])
            for k, q in ((k, per_method[method]["quantiles"][k]) for k in _METRICS)
        }
    comparisons: dict[str, Any] = {}
    if baseline in methods:
        for method in methods:
            if method == baseline:
                continue
            pairs = [(m[method], m[baseline]) for m in complete.values()]
            entry = _compare(pairs)
            entry["by_template"] = {}
            entry["by_min_level"] = {}
            for key, field in (("by_template", "template"), ("by_min_level", "min_level")):
                groups: dict[str, list[Any]] = {}
                for a, b in pairs:
                    groups.setdefault(str(a[field]), []).append((a, b))
                entry[key] = {
                    g: {k: v for k, v in _compare(p).items() if not k.startswith("ratio_")}
                    | {"median_ratio_backups": (_compare(p)["ratio_backups"] or {}).get("q50")}
                    for g, p in sorted(groups.items())
                }
            comparisons[f"{method}/{baseline}"] = entry
    main = comparisons.get(f"apmdp/{baseline}", {})
    slip = float(settings.get("slip", 0.0))
    extra: dict[str, Any] = {}
    if slip > 0:
        extra["slip"] = _slip_summary(complete, methods, baseline, medians, comparisons, slip)
    return {
        "n_tasks": len(complete),
        "n_tasks_planned": int(settings.get("n_tasks", len(complete))),
        "complete": len(complete) >= int(settings.get("n_tasks", len(complete))),
        "faster": main.get("faster"),
        "fewer_backups": main.get("fewer_backups"),
        "fewer_backups_paper": main.get("fewer_backups_paper"),
        "medians": medians,
        "methods": per_method,
        "comparisons": comparisons,
        "paper": paper_figure(str(settings.get("world", "")), settings.get("levels", (0, 1, 2))),
        **extra,
        "settings": dict(settings),
    }


def _slip_summary(
    complete: Mapping[int, Mapping[str, Mapping[str, Any]]],
    methods: Sequence[str],
    baseline: str,
    medians: Mapping[str, Mapping[str, Any]],
    comparisons: Mapping[str, Mapping[str, Any]],
    slip: float,
) -> dict[str, Any]:
    """The slippery run's figures per method: gaps, success probabilities, time."""
    out: dict[str, Any] = {
        "slip": slip,
        "baseline": baseline if baseline in methods else None,
        "success_tolerance": SUCCESS_TOLERANCE,
        "methods": {},
    }
    for method in methods:
        rs = [(i, t[method]) for i, t in sorted(complete.items())]
        # The exact evaluation runs on solved rows only (the others record 0.0).
        evaluate = [
            float(r["seconds_evaluate"])
            for _, r in rs
            if r["status"] == "solved" and r.get("seconds_evaluate") is not None
        ]
        steps = [
            float(r["expected_steps"])
            for _, r in rs
            if r["status"] == "solved"
            and r.get("expected_steps") is not None
            and math.isfinite(float(r["expected_steps"]))
        ]
        probs = [p for p in (success_probability(r) for _, r in rs) if p is not None]
        entry: dict[str, Any] = {
            "n": len(rs),
            "median_seconds": medians[method]["seconds"],
            "median_seconds_evaluate": float(np.median(evaluate)) if evaluate else None,
            "median_expected_steps": float(np.median(steps)) if steps else None,
            "success_1": sum(p == 1.0 for p in probs),
            "min_success_probability": min(probs) if probs else None,
        }
        if method != baseline and baseline in methods:
            gaps = [(i, float(r["gap"])) for i, r in rs if r.get("gap") is not None]
            worst = max(gaps, key=lambda g: g[1]) if gaps else None
            below = [
                (i, pb)
                for i, t in sorted(complete.items())
                for p, pb in [(success_probability(t[method]), success_probability(t[baseline]))]
                if p is not None and pb is not None and p < pb - SUCCESS_TOLERANCE
            ]
            entry |= {
                "gap": {
                    "n": len(gaps),
                    "median": float(np.median([g for _, g in gaps])) if gaps else None,
                    "worst": None if worst is None else worst[1],
                    "worst_task": None if worst is None else worst[0],
                    "quantiles": _quantiles([g for _, g in gaps]),
                },
                "success_below_baseline": {
                    "count": len(below),
                    "where_baseline_1": sum(pb == 1.0 for _, pb in below),
                    "tasks": [i for i, _ in below],
                },
                "faster": comparisons[f"{method}/{baseline}"]["faster"],
            }
        out["methods"][method] = entry
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v != 0 and abs(v) < 10 ** (-digits):
            return f"{v:.2e}"
        return f"{v:.{digits}f}" if abs(v) < 1000 else f"{v:,.0f}"
    return str(v)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.2f} %"


def slip_lines(summary: Mapping[str, Any]) -> list[str]:
    """One line per compared method of a slippery run's summary (none for slip 0).

    The gap's median and worst, the tasks whose success probability is below the
    baseline's, and how often the method was faster.
    """
    slip = summary.get("slip")
    if not slip:
        return []
    base = slip["baseline"]
    out = []
    for m, e in slip["methods"].items():
        g, below = e.get("gap"), e.get("success_below_baseline")
        if g is None or below is None:
            continue
        out.append(
            f"slip {slip['slip']:g}, {m}: gap to {base} median {_pct(g['median'])}, worst "
            f"{_pct(g['worst'])} ({g['n']} tasks); success below {base}'s on "
            f"{below['count']} ({below['where_baseline_1']} where its is 1); faster in "
            f"{e['faster']} of {e['n']}"
        )
    return out


def _slip_markdown(slip: Mapping[str, Any]) -> list[str]:
    base = slip["baseline"]
    lines = [
        "",
        f"## Slippery world (slip {slip['slip']:g}): expected steps and success",
        "",
        "Every policy evaluated exactly on the product (a Markov chain). Gap: (E[steps] - "
        f"E[steps] of {base or 'the baseline'}) / the latter, on tasks where both are finite. "
        f"Success below: the success probability is below {base}'s by more than "
        f"{slip['success_tolerance']:g} (a method without a policy counts 0). Seconds "
        "exclude the check and the exact evaluation (its median beside).",
        "",
        "| method | median gap | worst gap (task) | gap defined | success below (where "
        f"{base}'s is 1) | success 1 | min success | faster than {base} | median seconds "
        "| median evaluate s | median E[steps] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m, e in slip["methods"].items():
        g = e.get("gap")
        below = e.get("success_below_baseline")
        lines.append(
            f"| {m} | {_pct(g['median']) if g else '-'} | "
            + (f"{_pct(g['worst'])} ({g['worst_task']})" if g and g["worst"] is not None else "-")
            + f" | {g['n'] if g else '-'} | "
            + (f"{below['count']} ({below['where_baseline_1']})" if below else "-")
            + f" | {e['success_1']} of {e['n']} | {_fmt(e['min_success_probability'], 6)} | "
            f"{_fmt(e.get('faster'))} | {_fmt(e['median_seconds'], 4)} | "
            f"{_fmt(e['median_seconds_evaluate'], 4)} | {_fmt(e['median_expected_steps'])} |"
        )
    worse = {
        m: e["success_below_baseline"]["tasks"]
        for m, e in slip["methods"].items()
        if e.get("success_below_baseline", {}).get("tasks")
    }
    for m, tasks in worse.items():
        lines += ["", f"{m}: success below {base}'s on tasks {', '.join(map(str, tasks))}."]
    return lines


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The summary as a Markdown report (the paper's figures beside ours)."""
    s = summary["settings"]
    n = summary["n_tasks"]
    slip = summary.get("slip")
    lines = [
        f"# Benchmark: {s.get('world')} — {n} tasks" + (f", slip {slip['slip']:g}" if slip else ""),
        "",
        f"Objective `{s.get('objective')}`, templates {s.get('templates_name')}, levels "
        f"{s.get('levels')}, seed {s.get('seed')}, executor {s.get('executor')} "
        f"(jobs {s.get('jobs')}), solver options {s.get('plan_options')}.",
        "",
    ]
    if not summary.get("complete", True):
        lines += [f"**Incomplete run**: {n} of {summary['n_tasks_planned']} tasks finished.", ""]
    paper = summary.get("paper")
    lines += ["## AP-MDP against P-MDP", ""]
    lines += [
        "| | faster | fewer backups | fewer backups (paper count) |",
        "|---|---:|---:|---:|",
        f"| this run (of {n}) | {_fmt(summary['faster'])} | {_fmt(summary['fewer_backups'])} "
        f"| {_fmt(summary.get('fewer_backups_paper'))} |",
    ]
    if paper:
        lines.append(f"| the paper (of 100) | {paper['faster']} | {paper['fewer_backups']} | |")
    if slip:
        lines += _slip_markdown(slip)
    lines += ["", "## Per method (solved tasks; medians)", ""]
    lines += [
        "| method | solved | other statuses | seconds | backups | backups (paper) | length "
        "| longer than optimal | fallbacks |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for m, e in summary["methods"].items():
        med = summary["medians"][m]
        st = dict(e["status"])
        solved = st.pop("solved", 0)
        other = ", ".join(f"{k} {v}" for k, v in sorted(st.items())) or "-"
        lines.append(
            f"| {m} | {solved} | {other} | {_fmt(med['seconds'], 4)} | {_fmt(med['backups'])} "
            f"| {_fmt(med['backups_paper'])} | {_fmt(med['length'])} | {e['suboptimal']} "
            f"| {e['fallbacks']} |"
        )
    lines += ["", "## Quantiles (10/25/50/75/90 %)", ""]
    lines += [
        "| method | metric | q10 | q25 | q50 | q75 | q90 |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for m, e in summary["methods"].items():
        for k, q in e["quantiles"].items():
            if q is None:
                continue
            lines.append(f"| {m} | {k} | " + " | ".join(_fmt(v, 4) for v in q.values()) + " |")
    for name, c in summary["comparisons"].items():
        lines += ["", f"## {name}", ""]
        lines.append(
            f"Both solved: {c['n']}; faster {c['faster']}, fewer backups {c['fewer_backups']} "
            f"(paper count {c['fewer_backups_paper']}), longer plan {c['longer_plan']}."
        )
        lines += ["", "| ratio | q10 | q25 | q50 | q75 | q90 |", "|---|---:|---:|---:|---:|---:|"]
        for k in ("seconds", "backups", "backups_paper"):
            q = c[f"ratio_{k}"]
            if q is not None:
                lines.append(f"| {k} | " + " | ".join(_fmt(v) for v in q.values()) + " |")
        for key, title in (("by_template", "template"), ("by_min_level", "lowest level")):
            lines += [
                "",
                f"| {title} | tasks | faster | fewer backups | median backup ratio |",
                "|---|---:|---:|---:|---:|",
            ]
            for g, e in c[key].items():
                lines.append(
                    f"| `{g}` | {e['n']} | {e['faster']} | {e['fewer_backups']} "
                    f"| {_fmt(e['median_ratio_backups'])} |"
                )
    return "\n".join(lines) + "\n"
