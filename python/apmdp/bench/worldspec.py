"""Worlds named on the command line: ``e1``, ``grid:10x10x16:25``, or a world file."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from apmdp._messages import quote
from apmdp.errors import InvalidArgumentError

if TYPE_CHECKING:
    from apmdp.env.world import World

__all__ = ["GRID_SPEC", "load_world"]

#: ``grid:ROOMS_XxROOMS_YxFLOORS:ROOMSIZE`` with an optional ``:CONNECTION``.
GRID_SPEC = re.compile(r"^grid:(\d+)x(\d+)x(\d+):(\d+)(?::(shaft|stairs|open))?$")
#: The most digits of one number in a grid spec (the world's size limits refuse far less).
_MAX_DIGITS = 9


def load_world(spec: str) -> World:
    """The world a benchmark spec names.

    Args:
        spec: a built-in world's name (``"e1"``, ``"e2"``, ``"drone"``), a generated grid
            ``"grid:RXxRYxF:S"`` (``rooms_x`` x ``rooms_y`` rooms per floor, ``F`` floors,
            rooms of ``S`` x ``S`` cells; optionally ``":shaft"``, ``":stairs"`` or
            ``":open"``), or the path of a ``.toml`` / ``.json`` world file.

    Returns:
        The :class:`apmdp.World`.

    Raises:
        InvalidArgumentError: the spec is none of these.
        WorldError: the grid parameters or the world file are bad.
    """
    from apmdp import worlds
    from apmdp.env.world import World

    if not isinstance(spec, str) or not spec:
        raise InvalidArgumentError(f"world spec must be a non-empty string, got {quote(spec)}")
    if spec in worlds.names():
        return worlds.get(spec)
    m = GRID_SPEC.match(spec)
    if m is not None:
        big = [g for g in m.groups()[:4] if len(g.lstrip("0")) > _MAX_DIGITS]
        if big:
            raise InvalidArgumentError(
                f"world spec {quote(spec, 60)}: {quote(big[0], 20)} is too large a number "
                f"(at most {_MAX_DIGITS} digits)"
            )
        rx, ry, nf, size = (int(g) for g in m.groups()[:4])
        connection = m.group(5) or "shaft"
        return worlds.grid(rx, ry, nf, size, connection=connection, name=spec)
    if spec.startswith("grid:"):
        raise InvalidArgumentError(
            f"world spec {quote(spec)} is not grid:ROOMS_XxROOMS_YxFLOORS:ROOMSIZE[:CONNECTION]"
        )
    path = Path(spec)
    if path.suffix in (".toml", ".json"):
        if not path.is_file():
            raise InvalidArgumentError(f"world file {quote(spec)} does not exist")
        return World.load(path)
    raise InvalidArgumentError(
        f"unknown world {quote(spec)}: expected one of {', '.join(worlds.names())}, "
        "grid:RXxRYxF:S or a .toml/.json world file"
    )
