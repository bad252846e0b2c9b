"""Animations of a flight: a GIF (matplotlib + Pillow) or the HTML viewer with a player.

Frame k shows the world, the trajectory flown up to step k (slips in orange) and the drone.
Both files are written to a temporary name and renamed.
"""

from __future__ import annotations

import io
import os
from typing import TYPE_CHECKING, Any

from apmdp._fileio import atomic_write_bytes
from apmdp.sim.flight import Flight

if TYPE_CHECKING:
    from apmdp.env.world import World

__all__ = ["flight_frames", "save_flight_html", "save_gif", "step_text"]


def step_text(flight: Flight, k: int) -> str:
    """A line describing frame k of a flight (0 = the start)."""
    if k == 0:
        first = flight.plans[0] if flight.plans else None
        if first is None:
            plan = "; no plan"
        elif flight.mode == "policy":
            plan = "; following the slippery plan's policy (no re-plan)"
        else:
            plan = f"; plan of {first} moves"
        return f"start {flight.start}{plan}"
    step = flight.steps[k - 1]
    m = step.move
    if m.slipped:
        text = f"{m.intended}, SLIPPED {m.actual} -> {m.after}"
    else:
        text = f"{m.actual} -> {m.after}"
    if step.replanned is not None:
        n = step.replanned
        text += f"; re-planned: {n} move{'s' if n != 1 else ''}"
    return text


def flight_frames(flight: Flight) -> list[dict[str, Any]]:
    """The frames of a flight for :func:`apmdp.viz.html.html_page`."""
    frames = [{"cell": list(flight.start), "text": step_text(flight, 0), "slipped": False}]
    for k, step in enumerate(flight.steps, start=1):
        frames.append(
            {
                "cell": list(step.move.after),
                "text": step_text(flight, k),
                "slipped": step.move.slipped,
            }
        )
    return frames


def save_flight_html(
    world: World, flight: Flight, path: str | os.PathLike[str], **kwargs: Any
) -> None:
    """Write the HTML viewer animating a flight.

    Args:
        world: The arena.
        flight: The flight.
        path: The HTML file.
        **kwargs: ``title`` and ``command``, passed to the viewer.
    """
    from apmdp.viz.html import save_html

    kwargs.setdefault("title", f"apmdp flight in {world.name}: {flight.outcome}")
    save_html(world, path, formula=flight.formula, frames=flight_frames(flight), **kwargs)


def save_gif(
    world: World,
    flight: Flight,
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    frame_ms: int = 450,
    dpi: int = 70,
    progress: bool = False,
) -> None:
    """Write an animated GIF of a flight.

    Args:
        world: The arena.
        flight: The flight.
        path: The GIF file.
        title: The title (default: the task and the outcome).
        frame_ms: Milliseconds per frame (the last frame is held three times longer).
        dpi: Resolution of the frames.
        progress: Show a progress bar (tqdm) while the frames are drawn.

    Raises:
        MissingDependencyError: Without matplotlib (and Pillow, which it brings).
    """
    from apmdp.viz._deps import require
    from apmdp.viz.png import draw_path, scene_figure
    from apmdp.viz.scene import scene_of

    require("matplotlib")
    image = require("PIL.Image")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, ax, hz = scene_figure(
        scene_of(world), title or f"{flight.formula}  ({flight.outcome})", size=(7, 6)
    )
    FigureCanvasAgg(fig)
    caption = fig.text(0.02, 0.86, "", fontsize=9, color="#222222")
    cells = flight.cells
    images = []
    from tqdm import tqdm

    for k in tqdm(range(len(cells)), desc="gif frames", disable=not progress, leave=False):
        artists = draw_path(ax, cells[: k + 1], hz, colour="#d81b60", ends=False)
        slipped = k > 0 and flight.steps[k - 1].move.slipped
        x, y, z = cells[k]
        artists.append(
            ax.scatter(
                [x],
                [y],
                [(z - 1) * hz + 0.05],
                s=160,
                c="#ff9800" if slipped else "#d81b60",
                edgecolors="white",
                depthshade=False,
                zorder=1010.0,
            )
        )
        caption.set_text(f"step {k}: {step_text(flight, k)}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        images.append(image.open(io.BytesIO(buf.getvalue())).convert("P", palette=image.ADAPTIVE))
        for a in artists:
            a.remove()
    durations = [frame_ms] * len(images)
    durations[-1] = frame_ms * 4
    out = io.BytesIO()
    images[0].save(
        out, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0
    )
    atomic_write_bytes(path, out.getvalue())
