"""A generator of large hierarchical gridworlds, vectorised (no Python loop per cell).

Layout: every floor is ``rooms_x x rooms_y`` rooms of ``room_size`` cells; rooms are
numbered as in the reference, ``room = ix + rooms_x * iy + rooms_x * rooms_y * (f - 1) + 1``
(ix, iy 0-based room column and row, f the floor). How floors connect (``connection``):

- ``"shaft"``: two z-layers per floor, the rooms' layer and above it a ceiling layer that is
  wall except over the shaft room (``shaft`` = its 1-based (column, row), default
  ``(1, rooms_y)``); the shaft rooms stack into a column linking all floors. This is the
  reference's E2 layout: ``grid(3, 2, 6, 10)`` is E2.
- ``"stairs"``: two z-layers per floor; the ceiling layer is wall except one cell, at the
  far corner (X, Y) on odd floors and at (1, 1) on even floors, so climbing crosses every
  floor.
- ``"open"``: one z-layer per floor and no ceiling: every cell can move up and down (the
  drone arena).

``internal_walls=True`` puts a wall between neighbouring rooms of a floor (on the east and
north edge of a room that has a neighbour there), with one door in the middle of each wall;
it needs rooms of at least 3x3 cells.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from apmdp import limits
from apmdp.env.hierarchy import Partition
from apmdp.env.world import World
from apmdp.errors import WorldError

__all__ = ["CONNECTIONS", "MAX_GRID_CELLS", "grid"]

CONNECTIONS = ("shaft", "stairs", "open")
#: Upper bound on X*Y*Z (walls included) of a generated world; below it, the memory limit
#: of :mod:`apmdp.limits` decides, at :data:`~apmdp.limits.GRID_CELL_BYTES_EACH` bytes per free
#: cell (8 GiB by default: about 1.8 x 10^8 free cells).
MAX_GRID_CELLS = limits.WORLD_CELLS


def _positive(value: object, what: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise WorldError(f"grid: {what} must be a positive integer, got {value!r}")
    if value < 1:
        shown = limits.format_int(int(value))
        raise WorldError(f"grid: {what} must be a positive integer, got {shown}")
    return int(value)


def _room_size(value: object) -> tuple[int, int]:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        s = _positive(value, "room_size")
        return s, s
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
        return _positive(value[0], "room_size[0]"), _positive(value[1], "room_size[1]")
    raise WorldError(f"grid: room_size must be an integer or (sx, sy), got {value!r}")


def grid(
    rooms_x: int,
    rooms_y: int,
    floors: int,
    room_size: int | Sequence[int],
    *,
    connection: str = "shaft",
    shaft: Sequence[int] | None = None,
    internal_walls: bool = False,
    start: Sequence[int] = (1, 1, 1),
    slip: float = 0.0,
    places: Mapping[str, object] | None = None,
    name: str | None = None,
) -> World:
    """Generate a hierarchical gridworld.

    Args:
        rooms_x: Rooms per floor along x.
        rooms_y: Rooms per floor along y.
        floors: Number of floors.
        room_size: Cells per room side, an integer or (sx, sy).
        connection: ``"shaft"``, ``"stairs"`` or ``"open"`` (see the module docstring).
        shaft: 1-based (column, row) of the shaft room (``connection="shaft"`` only);
            default ``(1, rooms_y)``.
        internal_walls: Walls with doors between neighbouring rooms.
        start: Start cell (x, y, z).
        slip: Slip probability.
        places: Named places, as for :class:`World`.
        name: The world's name (default from the parameters).

    Returns:
        The world. Every free cell is reachable from every other by construction, so the
        reachability check is skipped.

    Raises:
        WorldError: A bad parameter, named in the message.
    """
    rx = _positive(rooms_x, "rooms_x")
    ry = _positive(rooms_y, "rooms_y")
    nf = _positive(floors, "floors")
    sx, sy = _room_size(room_size)
    if not isinstance(connection, str) or connection not in CONNECTIONS:
        raise WorldError(
            f"grid: unknown connection {connection!r}; known: {', '.join(CONNECTIONS)}"
        )
    if not isinstance(internal_walls, (bool, np.bool_)):
        raise WorldError(f"grid: internal_walls must be a bool, got {internal_walls!r}")
    if internal_walls and (sx < 3 or sy < 3):
        raise WorldError(f"grid: internal walls need rooms of at least 3x3 cells, got {sx}x{sy}")
    if shaft is not None and connection != "shaft":
        raise WorldError(f"grid: shaft={shaft!r} given but connection is {connection!r}")
    if shaft is None:
        col, row = 1, ry
    else:
        ok = isinstance(shaft, Sequence) and not isinstance(shaft, str) and len(shaft) == 2
        col, row = (shaft[0], shaft[1]) if ok else (0, 0)
        ints = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (col, row))
        if not (ints and 1 <= col <= rx and 1 <= row <= ry):
            raise WorldError(
                f"grid: shaft must be a (column, row) in (1..{rx}, 1..{ry}), got {shaft!r}"
            )
    nx, ny = rx * sx, ry * sy
    layers = nf if connection == "open" else 2 * nf
    # Refused by arithmetic on the parameters, before any array exists: the grid cells
    # (numbered with int32) and the memory of the free cells (an upper bound: no walls).
    dims = "grid " + " x ".join(limits.format_int(v) for v in (nx, ny, layers))
    limits.check_size(
        dims, nx * ny * layers, limit=limits.WORLD_CELLS, unit=" cells", error=WorldError
    )
    ceiling = {"shaft": sx * sy, "stairs": 1, "open": 0}[connection]
    limits.check_size(
        dims,
        nf * (nx * ny + ceiling),
        bytes_each=limits.GRID_CELL_BYTES_EACH,
        unit=" free cells",
        error=WorldError,
    )

    xs = np.arange(nx, dtype=np.int32)
    ys = np.arange(ny, dtype=np.int32)
    ix, lx = xs // sx, xs % sx
    iy, ly = ys // sy, ys % sy
    base = (ix[None, :] + rx * iy[:, None] + 1).astype(np.int32)
    if internal_walls:
        east = (lx == sx - 1) & (ix < rx - 1)
        north = (ly == sy - 1) & (iy < ry - 1)
        wall = east[None, :] & (ly != sy // 2)[:, None]
        wall |= north[:, None] & (lx != sx // 2)[None, :]
        base[wall] = 0
    free = base > 0
    per_floor = rx * ry
    # The free cells layer by layer, without a [Z, Y, X] grid: a full layer's free cells
    # are the same on every floor (rooms shifted by per_floor), a ceiling layer's are the
    # shaft room's (or the stair cell).
    full_pos = np.flatnonzero(free.reshape(-1)).astype(np.int32)
    full_room = base.reshape(-1)[full_pos] - 1  # room index on floor 1
    ceil_pos = np.zeros(0, dtype=np.int32)
    if connection == "shaft":
        shaft_room = int(col) + rx * (int(row) - 1)
        ceil_pos = np.flatnonzero((base == shaft_room).reshape(-1)).astype(np.int32)
    per_layer: list[tuple[np.ndarray, np.ndarray, int]] = []  # (positions, rooms, floor)
    for f in range(nf):
        per_layer.append((full_pos, full_room, f))
        if connection == "stairs":
            y, x = (ny - 1, nx - 1) if f % 2 == 0 else (0, 0)
            ceil_pos = np.array([y * nx + x], dtype=np.int32)
        if connection != "open":
            per_layer.append((ceil_pos, full_room[np.searchsorted(full_pos, ceil_pos)], f))
    n = sum(int(pos.shape[0]) for pos, _, _ in per_layer)
    lin = np.empty(n, dtype=np.int32)
    room_index = np.empty(n, dtype=np.int32)
    at = 0
    for z, (pos, rooms, f) in enumerate(per_layer):
        k = int(pos.shape[0])
        np.add(pos, z * nx * ny, out=lin[at : at + k])
        np.add(rooms, per_floor * f, out=room_index[at : at + k])
        at += k
    part = _partition(room_index, per_floor, nf)
    recipe: dict[str, Any] = {
        "rooms_x": rx,
        "rooms_y": ry,
        "floors": nf,
        "room_size": [sx, sy],
        "connection": connection,
        "internal_walls": bool(internal_walls),
    }
    if connection == "shaft":
        recipe["shaft"] = [int(col), int(row)]
    label = name if name is not None else f"grid_{rx}x{ry}x{nf}_{sx}x{sy}_{connection}"
    return World._from_cells(
        lin,
        part,
        (nx, ny, layers),
        start=start,
        slip=slip,
        places=places,
        name=label,
        recipe=recipe,
    )


def _partition(room_index: np.ndarray, per_floor: int, floors: int) -> Partition:
    """The rooms and floors of a generated grid: rooms 1..R, floor f holds rooms of block f.

    Every room of the generator has free cells (walls take at most a room's east column and
    north row), so room k is index k - 1 and its floor is ``(k - 1) // per_floor + 1``.
    """
    n_rooms = per_floor * floors
    room_sizes = np.bincount(room_index, minlength=n_rooms)
    room_floor = (np.arange(n_rooms, dtype=np.int32) // per_floor).astype(np.int32)
    floor_index = (room_index // np.int32(per_floor)).astype(np.int32, copy=False)
    out = Partition(
        rooms=tuple(range(1, n_rooms + 1)),
        floors=tuple(range(1, floors + 1)),
        room_index=room_index,
        floor_index=floor_index,
        room_floor=room_floor,
        room_sizes=room_sizes,
        floor_sizes=room_sizes.reshape(floors, per_floor).sum(axis=1),
    )
    for a in (out.room_index, out.floor_index, out.room_floor, out.room_sizes, out.floor_sizes):
        a.setflags(write=False)
    return out
