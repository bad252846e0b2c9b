"""3D pictures of worlds and plans with matplotlib (PNG, written atomically).

Every z-layer is drawn as a plane of coloured room tiles (named colours for ``red_room`` and
the like, neutral tints for the other rooms) and dark wall tiles; openings between floors
(shafts, open ceilings) are translucent cyan columns; landmarks are gold stars; a plan is a
thick line through the centres of its cells, from a green start to a red end.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from typing import Any

from apmdp._fileio import atomic_write_bytes
from apmdp.viz._deps import require
from apmdp.viz.scene import Scene, scene_of

__all__ = [
    "draw_path",
    "figure_bytes",
    "plan_figure",
    "save_png",
    "scene_figure",
    "world_figure",
]

Cell = tuple[int, int, int]
_SHAFT = "#00bcd4"
_PLAN = "#111111"


def _height_scale(shape: tuple[int, int, int]) -> float:
    """Distance drawn between layers, so that tall and flat worlds both read well."""
    nx, ny, nz = shape
    return max(1.0, 0.6 * max(nx, ny) / max(nz - 1, 1))


def _layer_z(z: int) -> float:
    """Draw order of layer z's tiles (lower layers first: the view is from above)."""
    return 2.0 * z


def _draw_scene(ax: Any, scene: Scene, hz: float) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    nz = scene.shape[2]
    rooms_of_layer = [{r.room for r in scene.rects if r.z == z} for z in range(1, nz + 1)]
    for z in range(1, nz + 1):
        h = (z - 1) * hz
        # the upper layers of a floor that repeat the layer below are drawn fainter
        repeat = (
            z > 1
            and scene.layer_floor[z - 1] == scene.layer_floor[z - 2]
            and rooms_of_layer[z - 1] == rooms_of_layer[z - 2]
        )
        faces, colours, edges, walls = [], [], [], []
        for r in scene.rects:
            if r.z != z:
                continue
            quad = [
                (r.x0 - 0.5, r.y0 - 0.5, h),
                (r.x1 + 0.5, r.y0 - 0.5, h),
                (r.x1 + 0.5, r.y1 + 0.5, h),
                (r.x0 - 0.5, r.y1 + 0.5, h),
            ]
            if r.room == 0:
                walls.append(quad)
            else:
                faces.append(quad)
                colours.append(r.colour)
                edges.append("#333333" if r.outline else r.colour)
        if walls:
            pc = Poly3DCollection(walls, facecolors="#55575c", edgecolors="none", alpha=0.2)
            pc.set_zorder(_layer_z(z))
            ax.add_collection3d(pc)
        if faces:
            pc = Poly3DCollection(
                faces,
                facecolors=colours,
                edgecolors=edges,
                linewidths=0.6,
                alpha=0.38 if repeat else 0.82,
            )
            pc.set_zorder(_layer_z(z))
            ax.add_collection3d(pc)
    # openings between floors: the four sides of a translucent column
    for v in scene.links:
        if not v.between_floors:
            continue
        h0, h1 = (v.z - 1) * hz, v.z * hz
        xa, xb, ya, yb = v.x0 - 0.5, v.x1 + 0.5, v.y0 - 0.5, v.y1 + 0.5
        sides = []
        for (x0, y0), (x1, y1) in (
            ((xa, ya), (xb, ya)),
            ((xb, ya), (xb, yb)),
            ((xb, yb), (xa, yb)),
            ((xa, yb), (xa, ya)),
        ):
            sides.append([(x0, y0, h0), (x1, y1, h0), (x1, y1, h1), (x0, y0, h1)])
        area = (v.x1 - v.x0 + 1) * (v.y1 - v.y0 + 1)
        pc = Poly3DCollection(
            sides,
            facecolors=_SHAFT,
            edgecolors=_SHAFT,
            linewidths=0.9,
            alpha=0.16 * min(1.0, 8.0 / area) + 0.03,
        )
        pc.set_zorder(_layer_z(v.z) + 1.5)
        ax.add_collection3d(pc)
    # room labels: names of coloured rooms, numbers of the others (when there is room)
    label_numbers = len(scene.rooms) <= 60
    for info in scene.rooms.values():
        cx, cy, cz = info.centre
        if info.names:
            text = "\n".join(n.removesuffix("_room") for n in info.names)
            weight = "bold"
        elif label_numbers:
            text, weight = str(info.room), "normal"
        else:
            continue
        ax.text(
            cx,
            cy,
            (cz - 1) * hz,
            text,
            fontsize=7,
            ha="center",
            va="center",
            color="#111111",
            weight=weight,
            zorder=_layer_z(int(cz)) + 1,
        )
    for m in scene.landmarks:
        for c in m.cells:
            h = (c[2] - 1) * hz
            ax.scatter(
                [c[0]],
                [c[1]],
                [h],
                marker="*",
                s=190,
                c="#ffd400",
                edgecolors="#222222",
                linewidths=0.8,
                depthshade=False,
                zorder=990.0 + c[2],  # landmarks stay visible through the layers above
            )
        c = m.cells[0]
        ax.text(
            c[0] + 0.3,
            c[1] + 0.3,
            (c[2] - 1) * hz,
            m.name.replace("landmark_", "L"),
            fontsize=7,
            color="#222222",
            weight="bold",
            zorder=990.5 + c[2],
        )


def _z_labels(scene: Scene) -> list[str]:
    return [f"z={z} (F{f})" if f else f"z={z}" for z, f in enumerate(scene.layer_floor, 1)]


def _floor_caption(scene: Scene) -> str:
    parts = []
    for f in sorted(set(scene.layer_floor) - {0}):
        zs = [z for z, g in enumerate(scene.layer_floor, 1) if g == f]
        layers = f"z={zs[0]}" if len(zs) == 1 else f"z={zs[0]}-{zs[-1]}"
        names = scene.floor_names.get(f, ())
        parts.append(f"F{f}: {layers}" + (f" {'/'.join(names)}" if names else ""))
    return "floors  " + "   ".join(parts)


def draw_path(
    ax: Any,
    cells: Sequence[Cell],
    hz: float,
    *,
    colour: str = _PLAN,
    ends: bool = True,
) -> list[Any]:
    """Draw a path of cells on the axes of :func:`scene_figure`, above everything else.

    Args:
        ax: The 3D axes.
        cells: The cells, from the start.
        hz: The drawn distance between layers (from :func:`scene_figure`).
        colour: The line colour.
        ends: Mark the start (green dot) and the end (red cross).

    Returns:
        The artists drawn (so that animations can remove them).
    """
    if not cells:
        return []
    xs = [c[0] for c in cells]
    ys = [c[1] for c in cells]
    zs = [(c[2] - 1) * hz + 0.02 for c in cells]
    top = 1000.0
    out: list[Any] = []
    out += ax.plot(xs, ys, zs, color="white", linewidth=4.8, zorder=top, solid_capstyle="round")
    out += ax.plot(xs, ys, zs, color=colour, linewidth=2.4, zorder=top + 1, solid_capstyle="round")
    out.append(
        ax.scatter(xs[1:-1], ys[1:-1], zs[1:-1], s=10, c=colour, depthshade=False, zorder=top + 2)
    )
    if ends:
        out.append(_start_marker(ax, cells[0], hz))
        out.append(
            ax.scatter(
                [xs[-1]],
                [ys[-1]],
                [zs[-1]],
                s=120,
                marker="X",
                c="#e0102f",
                edgecolors="white",
                depthshade=False,
                zorder=top + 3,
                label="end",
            )
        )
    return out


def _start_marker(ax: Any, cell: Sequence[int], hz: float) -> Any:
    return ax.scatter(
        [cell[0]],
        [cell[1]],
        [(cell[2] - 1) * hz + 0.02],
        s=80,
        c="#1b9e3b",
        edgecolors="white",
        depthshade=False,
        zorder=1003.0,
        label="start",
    )


def _ticks(n: int) -> list[int]:
    step = max(1, (n + 9) // 10)
    return list(range(1, n + 1, step))


def scene_figure(
    scene: Scene, title: str | None, *, size: tuple[float, float] = (8, 7)
) -> tuple[Any, Any, float]:
    """A figure with a scene drawn on 3D axes.

    Args:
        scene: The scene (:func:`apmdp.viz.scene_of`).
        title: The title (default: the world's name).
        size: Figure size in inches.

    Returns:
        ``(figure, axes, hz)``; ``hz`` is the drawn distance between layers.

    Raises:
        MissingDependencyError: Without matplotlib.
    """
    require("matplotlib")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    nx, ny, nz = scene.shape
    hz = _height_scale(scene.shape)
    ax.set_xlim(0.5, nx + 0.5)
    ax.set_ylim(0.5, ny + 0.5)
    ax.set_zlim(0, max(nz - 1, 1) * hz)
    ax.set_box_aspect((nx, ny, max(nz - 1, 1) * hz), zoom=1.1)
    ax.view_init(elev=26, azim=-58)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zticks([(z - 1) * hz for z in range(1, nz + 1)])
    ax.set_zticklabels(_z_labels(scene), fontsize=7)
    ax.set_xticks(_ticks(nx))
    ax.set_yticks(_ticks(ny))
    ax.tick_params(labelsize=7)
    ax.xaxis.pane.set_alpha(0.0)
    ax.yaxis.pane.set_alpha(0.0)
    ax.zaxis.pane.set_alpha(0.0)
    ax.grid(False)
    _draw_scene(ax, scene, hz)
    fig.suptitle(title or f"world {scene.name}", fontsize=10)
    fig.text(0.5, 0.925, _floor_caption(scene), ha="center", fontsize=8, color="#444444")
    fig.text(
        0.5,
        0.006,
        "rooms: coloured if named, else numbered   * landmark   cyan: opening between floors"
        "   grey: walls",
        ha="center",
        fontsize=7,
        color="#555555",
    )
    fig.subplots_adjust(left=0.0, right=0.93, bottom=0.05, top=0.94)
    return fig, ax, hz


def world_figure(
    world: Any, *, title: str | None = None, size: tuple[float, float] = (8, 7)
) -> Any:
    """A matplotlib figure of a world in 3D.

    Args:
        world: The world.
        title: The title (default: the world's name).
        size: Figure size in inches.

    Returns:
        A :class:`matplotlib.figure.Figure` (not attached to pyplot).

    Raises:
        MissingDependencyError: Without matplotlib.
    """
    scene = scene_of(world)
    fig, ax, hz = scene_figure(scene, title, size=size)
    _start_marker(ax, scene.start, hz)
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    return fig


def plan_figure(
    world: Any,
    cells: Sequence[Cell],
    *,
    title: str | None = None,
    trail: Sequence[Cell] | None = None,
    size: tuple[float, float] = (8, 7),
) -> Any:
    """A matplotlib figure of a world with a plan drawn through it.

    Args:
        world: The world.
        cells: The plan's cells, from the start.
        title: The title.
        trail: Cells already flown (drawn grey), for animations.
        size: Figure size in inches.

    Returns:
        The figure.
    """
    fig, ax, hz = scene_figure(scene_of(world), title, size=size)
    if trail:
        draw_path(ax, trail, hz, colour="#888888", ends=False)
    draw_path(ax, cells, hz)
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    return fig


def figure_bytes(fig: Any, *, fmt: str = "png", dpi: int = 110) -> bytes:
    """Render a figure to image bytes (PNG by default)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def save_png(
    world: Any,
    path: str | os.PathLike[str],
    *,
    cells: Sequence[Cell] | None = None,
    title: str | None = None,
    dpi: int = 110,
) -> None:
    """Draw a world (and a plan) and write the PNG atomically.

    Args:
        world: The world.
        path: The PNG file.
        cells: The plan's cells, or None for the world alone.
        title: The title.
        dpi: Resolution.
    """
    if cells is None:
        fig = world_figure(world, title=title)
    else:
        fig = plan_figure(world, list(cells), title=title)
    atomic_write_bytes(path, figure_bytes(fig, dpi=dpi))
