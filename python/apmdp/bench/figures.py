"""The paper's figures redrawn: cumulative histograms of time, backups and AP/P ratios.

A slippery run adds :data:`SLIP_FIGURE`: each method's exact expected steps against
P-MDP's optimum per task (with the line y = x), and the distribution of the gaps.

matplotlib is imported lazily with the Agg backend (no display needed); every PNG is
written to a temporary name and renamed.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from apmdp.bench.files import write_bytes_atomic
from apmdp.bench.summary import by_task
from apmdp.errors import MissingDependencyError

__all__ = ["FIGURES", "SLIP_FIGURE", "plot_run", "plot_scaling", "plot_slip"]

#: File names of a run's figures.
FIGURES = ("cdf_time.png", "cdf_backups.png", "cdf_ratios.png")
#: File name of a slippery run's figure of the gaps (beside :data:`FIGURES`).
SLIP_FIGURE = "slip_gap.png"
_LABEL = {"apmdp": "AP-MDP", "pmdp": "P-MDP", "apmdp-level0": "AP-MDP level 0"}


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise MissingDependencyError("figures need matplotlib: pip install 'apmdp[viz]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())


def _log_axis(ax: Any, axis: str = "x") -> None:
    from matplotlib.ticker import NullFormatter

    getattr(ax, f"set_{axis}scale")("log")
    getattr(ax, f"{axis}axis").set_minor_formatter(NullFormatter())


def _cdf(ax: Any, values: Sequence[float], label: str) -> None:
    xs = sorted(values)
    if not xs:
        return
    ys = [(i + 1) / len(xs) for i in range(len(xs))]
    ax.step(xs, ys, where="post", label=f"{label} (n={len(xs)})")


def _solved(rows: Sequence[Mapping[str, Any]], method: str, key: str) -> list[float]:
    return [
        float(r[key])
        for r in rows
        if r["method"] == method and r["status"] == "solved" and r[key] is not None
    ]


def plot_run(
    rows: Sequence[Mapping[str, Any]], methods: Sequence[str], out_dir: Path, *, title: str
) -> list[Path]:
    """Draw a run's three figures into ``out_dir``.

    Args:
        rows: the run's rows.
        methods: the methods, in legend order.
        out_dir: where to write :data:`FIGURES`.
        title: a title naming the run (world, tasks, objective).

    Returns:
        The paths written.
    """
    plt = _pyplot()
    written = []
    for name, key, xlabel in (
        (FIGURES[0], "seconds", "planning time per task [s]"),
        (FIGURES[1], "backups", "backups per task (Bellman updates of one state)"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4))
        for m in methods:
            _cdf(ax, [max(v, 1e-6) for v in _solved(rows, m, key)], _LABEL.get(m, m))
        _log_axis(ax)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("fraction of tasks")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        _save(fig, out_dir / name)
        plt.close(fig)
        written.append(out_dir / name)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    tasks = by_task(rows)
    for ax, key, xlabel in (
        (axes[0], "seconds", "time ratio to P-MDP"),
        (axes[1], "backups", "backup ratio to P-MDP"),
    ):
        for m in methods:
            if m == "pmdp":
                continue
            ratios = [
                float(t[m][key]) / float(t["pmdp"][key])
                for t in tasks.values()
                if m in t
                and "pmdp" in t
                and t[m]["status"] == "solved"
                and t["pmdp"]["status"] == "solved"
                and t["pmdp"][key]
            ]
            _cdf(ax, [max(v, 1e-6) for v in ratios], f"{_LABEL.get(m, m)} / P-MDP")
        ax.axvline(1.0, color="grey", linestyle="--", linewidth=1)
        _log_axis(ax)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(xlabel + " (left of 1: AP-MDP wins)")
        ax.set_ylabel("fraction of tasks")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    _save(fig, out_dir / FIGURES[2])
    plt.close(fig)
    written.append(out_dir / FIGURES[2])
    return written


def plot_slip(
    rows: Sequence[Mapping[str, Any]],
    methods: Sequence[str],
    out_dir: Path,
    *,
    title: str,
    baseline: str = "pmdp",
) -> Path:
    """Draw a slippery run's gaps to the optimum into ``out_dir`` / :data:`SLIP_FIGURE`.

    Left: per task, each method's exact expected steps against the baseline's (the
    optimum), with the line y = x (on it: optimal). Right: the cumulative distribution of
    the rows' ``gap`` per method. Tasks where either expectation is infinite (success
    probability below 1) or the gap is undefined are left out; the legend counts the rest.

    Args:
        rows: the run's rows (with the slip columns).
        methods: the methods, in legend order.
        out_dir: the output folder.
        title: a title naming the run.
        baseline: the method whose expected steps are the optimum.

    Returns:
        The path written.
    """
    plt = _pyplot()
    tasks = by_task(rows)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.2))
    low, high = float("inf"), 0.0
    markers = iter("ox^sv+D*")
    for m in methods:
        if m == baseline:
            continue
        marker = next(markers, "o")
        pts = [
            (float(t[baseline]["expected_steps"]), float(t[m]["expected_steps"]))
            for t in tasks.values()
            if m in t and baseline in t and t[m].get("gap") is not None
        ]
        if pts:
            xs, ys = zip(*pts, strict=True)
            label = f"{_LABEL.get(m, m)} (n={len(pts)})"
            left.scatter(xs, ys, s=16, alpha=0.7, marker=marker, label=label)
            low, high = min(low, *xs, *ys), max(high, *xs, *ys)
        gaps = [
            100.0 * float(r["gap"]) for r in rows if r["method"] == m and r.get("gap") is not None
        ]
        _cdf(right, gaps, _LABEL.get(m, m))
    if high > 0:
        left.plot(
            [low, high], [low, high], color="grey", linestyle="--", linewidth=1, label="y = x"
        )
    left.set_xlabel(f"{_LABEL.get(baseline, baseline)}: expected steps (the optimum)")
    left.set_ylabel("the method's policy: expected steps")
    right.axvline(0.0, color="grey", linestyle="--", linewidth=1)
    right.set_ylim(0, 1.02)
    right.set_xlabel(f"gap to {_LABEL.get(baseline, baseline)}'s expected steps [%]")
    right.set_ylabel("fraction of tasks")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    path = out_dir / SLIP_FIGURE
    _save(fig, path)
    plt.close(fig)
    return path


def plot_scaling(table: Sequence[Mapping[str, Any]], path: Path, *, title: str) -> Path:
    """Log-log plot of median task time and peak memory against the number of cells.

    Args:
        table: rows with ``cells``, ``method``, ``median_seconds`` and ``peak_rss_mb``.
        path: the PNG to write.
        title: the figure's title.

    Returns:
        ``path``.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    methods = sorted({str(r["method"]) for r in table})
    for ax, key, ylabel in (
        (axes[0], "median_seconds", "median planning time per task [s]"),
        (axes[1], "peak_rss_mb", "peak resident memory [MB]"),
    ):
        for m in methods:
            pts = sorted(
                (float(r["cells"]), float(r[key]))
                for r in table
                if r["method"] == m and r.get("cells") and r.get(key)
            )
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=_LABEL.get(m, m))
        _log_axis(ax, "x")
        _log_axis(ax, "y")
        ax.set_xlabel("free cells")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    _save(fig, path)
    plt.close(fig)
    return path
