"""Tables of a benchmark run: AP-MDP against P-MDP, medians, quantiles, the paper's figures."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["PAPER_FIGURES", "paper_figure", "summarize", "summary_markdown"]

#: The paper's figures: tasks (of 100) where AP-MDP beats P-MDP, (faster, fewer backups).
PAPER_FIGURES: dict[tuple[str, str], tuple[int, int]] = {
    ("e1", "all"): (72, 71),
    ("e2", "all"): (86, 89),
    ("e1", "high"): (95, 99),
    ("e2", "high"): (100, 100),
}
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
_METRICS = ("seconds", "backups", "backups_paper", "length")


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


def _by_task(rows: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, Mapping[str, Any]]]:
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
    """
    tasks = _by_task(rows)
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
        "settings": dict(settings),
    }


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v != 0 and abs(v) < 10 ** (-digits):
            return f"{v:.2e}"
        return f"{v:.{digits}f}" if abs(v) < 1000 else f"{v:,.0f}"
    return str(v)


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The summary as a Markdown report (the paper's figures beside ours)."""
    s = summary["settings"]
    n = summary["n_tasks"]
    lines = [
        f"# Benchmark: {s.get('world')} — {n} tasks",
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
