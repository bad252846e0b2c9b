"""Pictures of planning automata with their guards (matplotlib PNG, written atomically).

States are laid out in columns by their distance from the initial state; the accepting
state is a double circle, the rejecting state is grey. Every edge carries its guard as a
minimal boolean formula over the task's propositions (``PlanningAutomaton.guard``), and
every self-loop its stay guard.
"""

from __future__ import annotations

import math
import os
from collections import deque
from typing import Any

from apmdp._fileio import atomic_write_bytes
from apmdp.viz._deps import require
from apmdp.viz.png import figure_bytes

__all__ = ["automaton_figure", "layout", "save_automaton_png"]


def layout(automaton: Any) -> dict[int, tuple[float, float]]:
    """Positions of the states: column = BFS distance from the initial state.

    The accepting state goes to the last column, the rejecting state below the others;
    unreachable states get a column of their own after the reachable ones.

    Args:
        automaton: A :class:`apmdp.ltl.PlanningAutomaton`.

    Returns:
        ``{state: (x, y)}``.
    """
    n = automaton.n_states
    dist = {automaton.initial: 0}
    todo = deque([automaton.initial])
    while todo:
        q = todo.popleft()
        for q2 in sorted({int(v) for v in automaton.delta[q]}):
            if q2 not in dist:
                dist[q2] = dist[q] + 1
                todo.append(q2)
    last = max(dist.values(), default=0) + 1
    for q in range(n):
        dist.setdefault(q, last)
    special = {automaton.accepting, automaton.rejecting} - {None, automaton.initial}
    top = max((d for q, d in dist.items() if q not in special), default=0)
    if automaton.accepting in special:
        dist[automaton.accepting] = top + 1
    columns: dict[int, list[int]] = {}
    for q in range(n):
        if q == automaton.rejecting and q in special:
            continue
        columns.setdefault(dist[q], []).append(q)
    pos: dict[int, tuple[float, float]] = {}
    for col, states in columns.items():
        k = len(states)
        for i, q in enumerate(sorted(states)):
            pos[q] = (2.8 * col, 2.5 * ((k - 1) / 2 - i))
    if automaton.rejecting is not None and automaton.rejecting not in pos:
        lowest = min(y for _, y in pos.values()) if pos else 0.0
        xs = [x for x, _ in pos.values()] or [0.0]
        pos[automaton.rejecting] = ((min(xs) + max(xs)) / 2, lowest - 2.5)
    return pos


def _blocked(pos: dict[int, tuple[float, float]], a: int, b: int, margin: float) -> bool:
    """Whether the straight edge a -> b passes within ``margin`` of another state."""
    (xa, ya), (xb, yb) = pos[a], pos[b]
    dx, dy = xb - xa, yb - ya
    seg = dx * dx + dy * dy or 1.0
    for q, (x, y) in pos.items():
        if q in (a, b):
            continue
        t = max(0.0, min(1.0, ((x - xa) * dx + (y - ya) * dy) / seg))
        if math.hypot(xa + t * dx - x, ya + t * dy - y) < margin:
            return True
    return False


def automaton_figure(automaton: Any, *, title: str | None = None) -> Any:
    """A matplotlib figure of a planning automaton with its guards.

    Args:
        automaton: A :class:`apmdp.ltl.PlanningAutomaton`.
        title: The title (default: the automaton's formula).

    Returns:
        A :class:`matplotlib.figure.Figure`.

    Raises:
        MissingDependencyError: Without matplotlib.
    """
    require("matplotlib")
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, FancyArrowPatch

    pos = layout(automaton)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    width = max(xs) - min(xs) + 4.0
    height = max(ys) - min(ys) + 3.2
    scale = min(1.0, 14.0 / width)
    fig = Figure(figsize=(max(5.0, width * scale * 1.05), max(3.0, height * scale * 1.05)))
    ax = fig.add_axes((0, 0, 1, 0.9))
    ax.set_xlim(min(xs) - 2.0, max(xs) + 2.0)
    ax.set_ylim(min(ys) - 1.8, max(ys) + 1.8)
    ax.set_aspect("equal")
    ax.axis("off")
    r = 0.42
    fs = 8 if automaton.n_states <= 12 else 6
    for q, (x, y) in pos.items():
        face = "#d5d5d5" if q == automaton.rejecting else "#ffffff"
        if q == automaton.accepting:
            face = "#d9f2dc"
        ax.add_patch(Circle((x, y), r, facecolor=face, edgecolor="#222222", lw=1.3, zorder=3))
        if q == automaton.accepting:
            ax.add_patch(Circle((x, y), r * 0.8, fill=False, edgecolor="#222222", lw=1.0, zorder=4))
        ax.text(x, y, str(q), ha="center", va="center", fontsize=10, zorder=5)
        note = "done" if q == automaton.accepting else "failed" if q == automaton.rejecting else ""
        if note:
            ax.text(
                x + r + 0.12, y - r * 0.7, note, ha="left", va="top", fontsize=7, color="#555555"
            )
    x0, y0 = pos[automaton.initial]
    ax.add_patch(
        FancyArrowPatch((x0 - 1.3, y0), (x0 - r, y0), arrowstyle="-|>", mutation_scale=12, lw=1.2)
    )
    ax.text(x0 - 1.35, y0 + 0.12, "start", fontsize=7, ha="left", va="bottom", color="#555555")
    box = {"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.9}
    for q, q2, guard in automaton.edges():
        (xa, ya), (xb, yb) = pos[q], pos[q2]
        back = any(a == q2 and b == q for a, b, _ in automaton.edges())
        rad = 0.25 if back else 0.0
        if not back and _blocked(pos, q, q2, r * 1.5):
            rad = 0.35  # bend around the states in between
        ax.add_patch(
            FancyArrowPatch(
                (xa, ya),
                (xb, yb),
                connectionstyle=f"arc3,rad={rad}",
                arrowstyle="-|>",
                mutation_scale=12,
                lw=1.1,
                shrinkA=r * 72 * scale * 0.9,
                shrinkB=r * 72 * scale * 0.9,
                color="#333333",
                zorder=2,
            )
        )
        mx, my = (xa + xb) / 2, (ya + yb) / 2
        dx, dy = xb - xa, yb - ya
        length = math.hypot(dx, dy) or 1.0
        off = -0.5 * rad * length
        mx, my = mx - dy / length * off, my + dx / length * off
        ax.text(mx, my, str(guard), ha="center", va="center", fontsize=fs, bbox=box, zorder=6)
    for q in range(automaton.n_states):
        loop = automaton.self_loop(q)
        if loop is None or q not in pos:
            continue
        x, y = pos[q]
        below = q == automaton.rejecting  # drawn under the others: its loop hangs below
        sign = -1.0 if below else 1.0
        ax.add_patch(
            FancyArrowPatch(
                (x - 0.2 * sign, y + sign * r * 0.95),
                (x + 0.2 * sign, y + sign * r * 0.95),
                connectionstyle="arc3,rad=-1.6",
                arrowstyle="-|>",
                mutation_scale=10,
                lw=1.0,
                color="#333333",
                zorder=2,
            )
        )
        ax.text(
            x,
            y + sign * (r + 0.62),
            str(loop),
            ha="center",
            va="top" if below else "bottom",
            fontsize=fs,
            bbox=box,
        )
    heading = title or (f"planning automaton of {automaton.formula}" if automaton.formula else "")
    fig.suptitle(heading, fontsize=10)
    fig.text(
        0.5,
        0.91,
        f"{automaton.n_states} states over {automaton.n_letters} letters",
        ha="center",
        fontsize=8,
        color="#555555",
    )
    return fig


def save_automaton_png(
    automaton: Any, path: str | os.PathLike[str], *, title: str | None = None, dpi: int = 120
) -> None:
    """Draw a planning automaton and write the PNG atomically.

    Args:
        automaton: A :class:`apmdp.ltl.PlanningAutomaton`.
        path: The PNG file.
        title: The title.
        dpi: Resolution.
    """
    atomic_write_bytes(path, figure_bytes(automaton_figure(automaton, title=title), dpi=dpi))
