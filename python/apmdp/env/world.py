"""The :class:`World`: a 3D gridworld with walls, a start, a slip and a room/floor hierarchy.

Cells are 1-based (x, y, z). The free cells are numbered 0..n-1 in the order (z, y, x)
with x varying fastest (the order of the text maps layer by layer, row by row); every
array over cells (``room_index``, masks, letters, the successor table) uses that order.
"""

from __future__ import annotations

import math
import os
import threading
import warnings
import weakref
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp import limits
from apmdp.env import dynamics
from apmdp.env.actions import DELTAS, action_id
from apmdp.env.hierarchy import BlockGraph, Hierarchy, Partition, partition
from apmdp.env.labels import Labelling, LetterLayout, PropositionSet
from apmdp.env.places import Place, validate_place_name
from apmdp.errors import (
    CellError,
    UnknownPlaceError,
    UnreachableCellsWarning,
    WorldError,
)

if TYPE_CHECKING:
    from apmdp.mdp import MDP

__all__ = ["Cell", "World", "check_world_size"]

Cell = tuple[int, int, int]
_MAX_CELLS = limits.WORLD_CELLS


#: Held while a world's hierarchy is built (rare; a per-world lock would not pickle).
_HIERARCHY_LOCK = threading.Lock()


def check_world_size(shape: Sequence[int], what: str) -> int:
    """Refuse a world grid too large to build, before anything of its size is allocated.

    The size policy is :mod:`apmdp.limits`: at most :data:`~apmdp.limits.WORLD_CELLS` grid
    cells, and no more than the memory limit at
    :data:`~apmdp.limits.WORLD_CELL_BYTES_EACH` bytes per grid cell (8 GiB by default:
    about 1.5 x 10^8 cells; ``APMDP_MEMORY_LIMIT`` changes it).

    Args:
        shape: The grid's (X, Y, Z) sizes (walls included), Python ints.
        what: The world as the input names it (``"grid"``, ``"world 'two_rooms'"``).

    Returns:
        The number of grid cells X * Y * Z.

    Raises:
        WorldError: The grid has too many cells, naming its sizes and the limit.
    """
    sizes = [int(v) for v in shape]
    cells = math.prod(sizes)
    return limits.check_size(
        f"{what} {' x '.join(limits.format_int(v) for v in sizes)}",
        cells,
        limit=limits.WORLD_CELLS,
        bytes_each=limits.WORLD_CELL_BYTES_EACH,
        unit=" cells",
        error=WorldError,
    )


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _names(names: object, what: str) -> Any:
    if isinstance(names, str) or (isinstance(names, Iterable) and not isinstance(names, bytes)):
        return names
    raise WorldError(
        f"{what} must be a proposition name or an iterable of names, got "
        f"{type(names).__name__} {names!r}"
    )


def as_int_array(values: object, what: str) -> np.ndarray:
    """``values`` as an integer numpy array, or a :class:`WorldError` naming ``what``."""
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise WorldError(f"{what} must be an integer array: {exc}") from None
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        raise WorldError(f"{what} must be an integer array, got dtype {arr.dtype}")
    return arr


class World:
    """A hierarchical 3D gridworld (level 0 cells, level 1 rooms, level 2 floors).

    Args:
        rooms: Integer array of shape (X, Y, Z), indexed ``[x-1, y-1, z-1]``: the room number
            (> 0) of every free cell, 0 for a wall.
        floors: The floor of every free cell: either a sequence of Z floor numbers (one per
            z-layer) or an integer array of shape (X, Y, Z) (ignored on walls). Every room
            must lie on one floor.
        start: The start cell, 1-based (x, y, z).
        slip: Slip probability in [0, 1] (see :mod:`apmdp.env.actions`).
        places: Named places, ``{name: Place | {"rooms": [...], "floors": [...], "cells":
            [[x, y, z], ...]}}``.
        name: The world's name.
        check_reachable: Warn (:class:`~apmdp.errors.UnreachableCellsWarning`) when some free
            cells cannot be reached from the start.

    Raises:
        WorldError: Malformed arrays, no free cell, a bad slip or a bad place.
        CellError: The start is out of bounds or a wall.
        RoomSplitError: A room has cells on two floors.
        UnknownPlaceError: A place names a room, floor or cell the world lacks.
        DuplicateNameError: A place name clashes with a canonical name.
    """

    def __init__(
        self,
        rooms: object,
        floors: object,
        *,
        start: Sequence[int] = (1, 1, 1),
        slip: float = 0.0,
        places: Mapping[str, object] | None = None,
        name: str = "world",
        check_reachable: bool = True,
    ) -> None:
        arr = as_int_array(rooms, "rooms")
        if arr.ndim != 3 or 0 in arr.shape:
            raise WorldError(f"rooms must be a non-empty (X, Y, Z) array, got shape {arr.shape}")
        check_world_size(arr.shape, f"world {name!r}" if isinstance(name, str) else "world")
        if arr.size and (int(arr.min()) < 0 or int(arr.max()) > np.iinfo(np.int32).max):
            raise WorldError(
                f"room numbers must be in 0..{np.iinfo(np.int32).max} (0 = wall), "
                f"got {int(arr.min())}..{int(arr.max())}"
            )
        room_zyx = np.array(arr.transpose(2, 1, 0), dtype=np.int32, order="C", copy=True)
        shape = (int(arr.shape[0]), int(arr.shape[1]), int(arr.shape[2]))
        floor_arg: np.ndarray
        farr = as_int_array(floors, "floors")
        if farr.ndim == 1:
            if farr.shape[0] != shape[2]:
                raise WorldError(
                    f"floors: expected {shape[2]} layer floors (one per z), got {farr.shape[0]}"
                )
            floor_arg = farr.astype(np.int64)
        elif farr.shape == arr.shape:
            floor_arg = np.ascontiguousarray(farr.transpose(2, 1, 0), dtype=np.int64)
        else:
            raise WorldError(
                f"floors must have one entry per z-layer ({shape[2]}) or shape {shape}, "
                f"got shape {farr.shape}"
            )
        self._setup_grid(room_zyx, floor_arg, shape, start, slip, places, name, check_reachable)

    # ----------------------------------------------------------------- construction

    @classmethod
    def _from_zyx(
        cls,
        room_zyx: np.ndarray,
        layer_floors: np.ndarray,
        *,
        start: Sequence[int],
        slip: float,
        places: Mapping[str, object] | None,
        name: str,
        check_reachable: bool,
        recipe: dict[str, Any] | None = None,
    ) -> World:
        """Build from a [Z, Y, X] int32 room array without copying (generators)."""
        self = cls.__new__(cls)
        nz, ny, nx = room_zyx.shape
        check_world_size((nx, ny, nz), f"world {name!r}" if isinstance(name, str) else "world")
        self._setup_grid(
            room_zyx,
            np.asarray(layer_floors, dtype=np.int64),
            (nx, ny, nz),
            start,
            slip,
            places,
            name,
            check_reachable,
        )
        self._recipe = recipe
        return self

    @classmethod
    def _from_cells(
        cls,
        lin: np.ndarray,
        part: Partition,
        shape: tuple[int, int, int],
        *,
        start: Sequence[int],
        slip: float,
        places: Mapping[str, object] | None,
        name: str,
        recipe: dict[str, Any] | None = None,
    ) -> World:
        """Build from the free cells' linear indices and their partition (generators).

        No [Z, Y, X] room grid is kept: :attr:`room_grid` is rebuilt from the cells when
        asked for. The caller guarantees that every free cell is reachable.

        Args:
            lin: int32 [n], sorted linear indices ``z*X*Y + y*X + x`` of the free cells.
            part: their partition into rooms and floors.
            shape: (X, Y, Z).
            start: The start cell.
            slip: The slip probability.
            places: Named places.
            name: The world's name.
            recipe: The generator's parameters (written to world files).
        """
        self = cls.__new__(cls)
        cells = math.prod(shape)
        limits.check_size(
            f"world {name!r}", cells, limit=limits.WORLD_CELLS, unit=" cells", error=WorldError
        )
        self._setup(None, lin, part, shape, start, slip, places, name, False)
        self._recipe = recipe
        return self

    def _setup_grid(
        self,
        room_zyx: np.ndarray,
        floor_arg: np.ndarray,
        shape: tuple[int, int, int],
        start: Sequence[int],
        slip: float,
        places: Mapping[str, object] | None,
        name: str,
        check_reachable: bool,
    ) -> None:
        """Set up from a [Z, Y, X] room grid and the floors (per layer or per grid cell)."""
        if not isinstance(name, str) or not name:
            raise WorldError(f"world name must be a non-empty string, got {name!r}")
        flat = room_zyx.reshape(-1)
        lin = np.flatnonzero(flat)
        n = int(lin.shape[0])
        if n == 0:
            raise WorldError(f"world {name!r} has no free cell")
        if n > _MAX_CELLS:
            raise WorldError(f"world {name!r} has {n} free cells; at most {_MAX_CELLS}")
        if floor_arg.ndim == 1:
            cell_floor = floor_arg[lin // (shape[0] * shape[1])]
        else:
            cell_floor = floor_arg.reshape(-1)[lin]
        lin = lin.astype(np.int32)  # X*Y*Z <= limits.WORLD_CELLS < 2**31
        self._lin = lin
        self._shape = shape
        part = partition(flat[lin], cell_floor, self._coords_of)
        del cell_floor
        room_zyx.setflags(write=False)
        self._setup(room_zyx, lin, part, shape, start, slip, places, name, check_reachable)

    def _setup(
        self,
        room_zyx: np.ndarray | None,
        lin: np.ndarray,
        part: Partition,
        shape: tuple[int, int, int],
        start: Sequence[int],
        slip: float,
        places: Mapping[str, object] | None,
        name: str,
        check_reachable: bool,
    ) -> None:
        if not isinstance(name, str) or not name:
            raise WorldError(f"world name must be a non-empty string, got {name!r}")
        if not isinstance(check_reachable, (bool, np.bool_)):
            raise WorldError(f"check_reachable must be a bool, got {check_reachable!r}")
        if places is not None and not isinstance(places, Mapping):
            raise WorldError(
                f"places must be a mapping of names to places, got {type(places).__name__} "
                f"{places!r}"
            )
        self._name = name
        self._shape = shape
        self._recipe: dict[str, Any] | None = None
        self._room_zyx = room_zyx
        lin.setflags(write=False)
        self._lin = lin
        self._rooms, self._floors = part.rooms, part.floors
        self._room_index, self._floor_index = part.room_index, part.floor_index
        self._room_floor = part.room_floor
        self._room_sizes, self._floor_sizes = part.room_sizes, part.floor_sizes
        self._room_pos = {r: k for k, r in enumerate(self._rooms)}
        self._floor_pos = {f: k for k, f in enumerate(self._floors)}

        self._slip = self._check_slip(slip)
        self._start = self._check_cell(start, "start")
        self._start_index = self.index_of(self._start)

        self._places: dict[str, Place] = {}
        for pname in sorted(places or {}):
            self._places[validate_place_name(pname)] = self._check_place(
                pname, Place.coerce(pname, (places or {})[pname])
            )
        self._labelling = Labelling(self)

        self._succ: np.ndarray | None = None
        self._slab: tuple[int, int, np.ndarray] | None = None
        self._csr: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._hierarchy: Hierarchy | None = None
        self._mdp: dict[float, MDP] = {}
        self._reach: np.ndarray | None = None
        if check_reachable:
            self._warn_unreachable()

    @staticmethod
    def _check_slip(slip: object) -> float:
        if isinstance(slip, (bool, np.bool_)) or not isinstance(
            slip, (int, float, np.integer, np.floating)
        ):
            raise WorldError(f"slip must be a number in [0, 1], got {slip!r}")
        s = float(slip)
        if not 0.0 <= s <= 1.0:
            raise WorldError(f"slip must be in [0, 1], got {slip!r}")
        return s

    def _check_cell(self, cell: object, what: str = "cell") -> Cell:
        if type(cell) is tuple and len(cell) == 3:  # the common case, checked cheaply
            x, y, z = cell
            if type(x) is int and type(y) is int and type(z) is int:
                nx, ny, nz = self._shape
                if 0 < x <= nx and 0 < y <= ny and 0 < z <= nz and self._free_index(x, y, z) >= 0:
                    return cell
        coords: list[int] = []
        if isinstance(cell, Iterable) and not isinstance(cell, (str, bytes)):
            for v in cell:
                if not _is_int(v):
                    coords = []
                    break
                coords.append(int(v))
                if len(coords) > 3:
                    break
        if len(coords) != 3:
            raise CellError(
                f"{what} {limits.format_value(cell)} is not a cell (x, y, z) of three integers"
            )
        x, y, z = coords
        nx, ny, nz = self._shape
        if not (1 <= x <= nx and 1 <= y <= ny and 1 <= z <= nz):
            shown = ", ".join(limits.format_int(v) for v in coords)
            raise CellError(f"{what} ({shown}) is out of bounds (1..{nx}, 1..{ny}, 1..{nz})")
        if self._free_index(x, y, z) < 0:
            raise CellError(f"{what} ({x}, {y}, {z}) is a wall")
        return (x, y, z)

    def _free_index(self, x: int, y: int, z: int) -> int:
        """The free-cell index of an in-bounds cell, -1 for a wall."""
        nx, ny, _ = self._shape
        v = (z - 1) * nx * ny + (y - 1) * nx + (x - 1)
        lin = self._lin
        # the key in lin's own dtype: a Python int would make numpy cast all of lin
        i = int(lin.searchsorted(lin.dtype.type(v)))
        return i if i < lin.shape[0] and int(lin[i]) == v else -1

    def _check_place(self, name: str, place: Place) -> Place:
        for r in place.rooms:
            if r not in self._room_pos:
                raise UnknownPlaceError(
                    f"place {name!r} names room {r}, which world {self._name!r} lacks "
                    f"(rooms {self._rooms[0]}..{self._rooms[-1]})"
                )
        for f in place.floors:
            if f not in self._floor_pos:
                raise UnknownPlaceError(
                    f"place {name!r} names floor {f}, which world {self._name!r} lacks "
                    f"(floors {self._floors[0]}..{self._floors[-1]})"
                )
        for c in place.cells:
            try:
                self._check_cell(c, f"place {name!r}: cell")
            except CellError as exc:
                raise UnknownPlaceError(str(exc)) from None
        return place

    def _warn_unreachable(self) -> None:
        reach = self.reachable()
        missing = ~reach
        k = int(missing.sum())
        if not k:
            return
        labels = dynamics.components(self.successor_table(), missing)
        uniq, first, sizes = np.unique(labels, return_index=True, return_counts=True)
        cells = np.flatnonzero(missing)
        order = np.argsort(-sizes, kind="stable")[:5]
        parts = [f"{int(sizes[i])} cells at {self.cell_at(int(cells[first[i]]))}" for i in order]
        more = f", and {uniq.size - order.size} more" if uniq.size > order.size else ""
        warnings.warn(
            UnreachableCellsWarning(
                f"world {self._name!r}: {k} of {self.n_cells} free cells are unreachable from "
                f"the start {self._start}, in {uniq.size} region(s): {'; '.join(parts)}{more}"
            ),
            stacklevel=4,
        )

    # ----------------------------------------------------------------- geometry

    @property
    def name(self) -> str:
        """The world's name."""
        return self._name

    @property
    def shape(self) -> tuple[int, int, int]:
        """(X, Y, Z) sizes of the grid (walls included)."""
        return self._shape

    @property
    def n_cells(self) -> int:
        """Number of free cells."""
        return int(self._lin.shape[0])

    @property
    def start(self) -> Cell:
        """The start cell (x, y, z)."""
        return self._start

    @property
    def start_index(self) -> int:
        """Free-cell index of the start."""
        return self._start_index

    @property
    def slip(self) -> float:
        """The world's slip probability."""
        return self._slip

    @property
    def rooms(self) -> tuple[int, ...]:
        """Room numbers, sorted; ``rooms[room_index[i]]`` is the room of cell i."""
        return self._rooms

    @property
    def floors(self) -> tuple[int, ...]:
        """Floor numbers, sorted; ``floors[floor_index[i]]`` is the floor of cell i."""
        return self._floors

    @property
    def room_index(self) -> np.ndarray:
        """int32 [n_cells]: 0-based index into :attr:`rooms` of every free cell's room."""
        return self._room_index

    @property
    def floor_index(self) -> np.ndarray:
        """int32 [n_cells]: 0-based index into :attr:`floors` of every free cell's floor."""
        return self._floor_index

    @property
    def room_floor_index(self) -> np.ndarray:
        """int32 [len(rooms)]: index into :attr:`floors` of every room's floor."""
        return self._room_floor

    @property
    def room_sizes(self) -> np.ndarray:
        """int64 [len(rooms)] (read-only): free cells per room."""
        return self._room_sizes

    @property
    def floor_sizes(self) -> np.ndarray:
        """int64 [len(floors)] (read-only): free cells per floor."""
        return self._floor_sizes

    @property
    def places(self) -> Mapping[str, Place]:
        """The named places (read-only), by name."""
        return MappingProxyType(self._places)

    @property
    def room_grid(self) -> np.ndarray:
        """int32 [Z, Y, X] (read-only): room number of every cell, 0 on walls.

        A generated grid keeps only its free cells; its room grid is built here on first
        use (4 bytes per grid cell) and kept.
        """
        if self._room_zyx is None:
            nx, ny, nz = self._shape
            flat = np.zeros(nz * ny * nx, dtype=np.int32)
            flat[self._lin] = np.asarray(self._rooms, dtype=np.int32)[self._room_index]
            grid = flat.reshape(nz, ny, nx)
            grid.setflags(write=False)
            self._room_zyx = grid
        return self._room_zyx

    def _coords_of(self, i: int) -> Cell:
        nx, ny, _ = self._shape
        v = int(self._lin[i])
        return (v % nx + 1, (v // nx) % ny + 1, v // (nx * ny) + 1)

    def free_cells(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """1-based coordinates of the free cells, in index order.

        Args:
            lo: First index (default 0).
            hi: End index, exclusive (default all).

        Returns:
            int32 [hi - lo, 3] array of (x, y, z).

        Raises:
            WorldError: ``lo`` or ``hi`` is not an integer (or ``None`` for ``hi``).
        """
        for what, v in (("lo", lo), ("hi", hi)):
            if not (_is_int(v) or (v is None and what == "hi")):
                raise WorldError(f"free_cells: {what} must be an integer, got {v!r}")
        lin = self._lin[lo:hi]
        nx, ny, _ = self._shape
        out = np.empty((lin.shape[0], 3), dtype=np.int32)
        out[:, 0] = lin % nx + 1
        out[:, 1] = (lin // nx) % ny + 1
        out[:, 2] = lin // (nx * ny) + 1
        return out

    def index_of(self, cell: Sequence[int]) -> int:
        """Free-cell index of a cell.

        Raises:
            CellError: If the cell is out of bounds or a wall.
        """
        x, y, z = self._check_cell(cell)
        return self._free_index(x, y, z)

    def cell_indices(self, cells: object) -> np.ndarray:
        """Free-cell indices of many cells at once, -1 where a cell is a wall or outside.

        Vectorised (one search over the sorted free cells): no world-sized array is built.

        Args:
            cells: integer array-like of shape [k, 3], 1-based (x, y, z).

        Returns:
            int64 [k].

        Raises:
            WorldError: ``cells`` is not an integer array of shape [k, 3].
        """
        arr = as_int_array(cells, "cells")
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise WorldError(f"cells must have shape [k, 3], got {arr.shape}")
        nx, ny, nz = self._shape
        at = arr.astype(np.int64) - 1
        inside = ((at >= 0) & (at < np.array([nx, ny, nz]))).all(axis=1)
        v = np.where(inside, at[:, 2] * (nx * ny) + at[:, 1] * nx + at[:, 0], 0)
        lin = self._lin
        v = v.astype(lin.dtype)  # < X*Y*Z: fits; another dtype would make numpy cast lin
        i = np.minimum(np.searchsorted(lin, v), lin.shape[0] - 1)
        return np.where(inside & (lin[i] == v), i, -1).astype(np.int64)

    def cell_at(self, index: int) -> Cell:
        """The (x, y, z) cell of a free-cell index.

        Raises:
            CellError: If the index is not in 0..n_cells-1.
        """
        if (
            isinstance(index, bool)
            or not isinstance(index, (int, np.integer))
            or not 0 <= index < self.n_cells
        ):
            raise CellError(f"cell index {index!r} is not in 0..{self.n_cells - 1}")
        return self._coords_of(int(index))

    def is_free(self, cell: Sequence[int]) -> bool:
        """Whether a cell is in bounds and not a wall."""
        try:
            self._check_cell(cell)
        except CellError:
            return False
        return True

    def room_of(self, cell: Sequence[int]) -> int:
        """Room number of a free cell."""
        return self._rooms[int(self._room_index[self.index_of(cell)])]

    def floor_of(self, cell: Sequence[int]) -> int:
        """Floor number of a free cell."""
        return self._floors[int(self._floor_index[self.index_of(cell)])]

    def floor_of_room(self, room: int) -> int:
        """Floor number of a room.

        Raises:
            UnknownPlaceError: If the world has no such room.
        """
        return self._floors[int(self._room_floor[self._room_k(room)])]

    def rooms_on_floor(self, floor: int) -> tuple[int, ...]:
        """Room numbers of a floor, sorted.

        Raises:
            UnknownPlaceError: If the world has no such floor.
        """
        k = self._floor_k(floor)
        on = self._room_floor.tolist()
        return tuple(r for r, f in zip(self._rooms, on, strict=True) if f == k)

    def _room_k(self, room: int) -> int:
        try:
            if not _is_int(room):
                raise TypeError
            return self._room_pos[int(room)]
        except (KeyError, TypeError):
            raise UnknownPlaceError(f"world {self._name!r} has no room {room!r}") from None

    def _floor_k(self, floor: int) -> int:
        try:
            if not _is_int(floor):
                raise TypeError
            return self._floor_pos[int(floor)]
        except (KeyError, TypeError):
            raise UnknownPlaceError(f"world {self._name!r} has no floor {floor!r}") from None

    # ----------------------------------------------------------------- dynamics

    def step(self, cell: Sequence[int], action: int | str) -> Cell:
        """The deterministic successor of a cell (a blocked move stays).

        Args:
            cell: A free cell (x, y, z).
            action: An action name (``"north"``, ...) or id 0..5.

        Returns:
            The successor cell.
        """
        x, y, z = self._check_cell(cell)
        dx, dy, dz = DELTAS[action_id(action)].tolist()
        nxt = (x + dx, y + dy, z + dz)
        return nxt if self.is_free(nxt) else (x, y, z)

    def successor_table(self) -> np.ndarray:
        """int32 [n_cells, 6] (read-only, cached): successor per action (north..down)."""
        if self._succ is None:
            succ = dynamics.successor_table(self._lin, self._shape)
            succ.setflags(write=False)
            self._succ = succ
        return self._succ

    def _successor_rows(self, lo: int, hi: int) -> np.ndarray:
        """``successor_table()[lo:hi]``, without building the table when it is not built.

        From a padded index grid of only the z-layers around those cells (one layer on
        each side), kept for the next call: reading the rows in increasing chunks, as the
        block graphs do, indexes every layer about three times and allocates nothing of the
        world's size (the whole table is 24 B per cell, the whole padded grid 4 B per grid
        cell). The grid is dropped after the last row.
        """
        if self._succ is not None:
            return self._succ[lo:hi]
        nx, ny, nz = self._shape
        lin, n = self._lin, self.n_cells
        layer = nx * ny
        px, py = nx + 2, ny + 2
        z0, z1 = int(lin[lo]) // layer, int(lin[hi - 1]) // layer
        za, zb = max(z0 - 1, 0), min(z1 + 1, nz - 1)
        # Read the kept slab once into a local: another thread may replace or drop
        # self._slab meanwhile, and each call must index the grid of its own layers.
        slab = self._slab
        if slab is None or slab[:2] != (za, zb):
            a = int(np.searchsorted(lin, lin.dtype.type(za * layer)))
            b = n if zb == nz - 1 else int(np.searchsorted(lin, lin.dtype.type((zb + 1) * layer)))
            grid = np.full((zb - za + 3) * px * py, -1, dtype=np.int32)
            for c in range(a, b, 1 << 20):
                d = min(c + (1 << 20), b)
                grid[self._slab_index(c, d, za)] = np.arange(c, d, dtype=np.int32)
            slab = (za, zb, grid)
            self._slab = slab
        grid = slab[2]
        offsets = np.array([dx + dy * px + dz * px * py for dx, dy, dz in DELTAS.tolist()])
        target = grid[self._slab_index(lo, hi, za)[:, None] + offsets[None, :]]
        out = np.where(target >= 0, target, np.arange(lo, hi, dtype=np.int32)[:, None])
        if hi >= n:
            self._slab = None
        return out.astype(np.int32, copy=False)

    def _slab_index(self, lo: int, hi: int, za: int) -> np.ndarray:
        """Positions of cells lo..hi-1 in a padded grid whose first real layer is ``za``."""
        nx, ny, _ = self._shape
        v = self._lin[lo:hi].astype(np.int64)
        z, rest = np.divmod(v, nx * ny)
        y, x = np.divmod(rest, nx)
        return (z - za + 1) * ((nx + 2) * (ny + 2)) + (y + 1) * (nx + 2) + (x + 1)

    def successors(self, cells: object) -> np.ndarray:
        """The successor table's rows of some cells, without building the whole table.

        Read from :meth:`successor_table` when it is built; otherwise computed from the
        cells' coordinates (one search over the sorted free cells per move), so a room's
        moves cost its own size, not the world's.

        Args:
            cells: int free-cell indices, shape [k].

        Returns:
            int32 [k, 6]: ``successor_table()[cells]``.

        Raises:
            CellError: an index outside 0..n_cells-1.
        """
        idx = as_int_array(cells, "cells").reshape(-1).astype(np.int64)
        if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= self.n_cells):
            raise CellError(f"cell indices must be in 0..{self.n_cells - 1}")
        if self._succ is not None:
            return self._succ[idx]
        nx, ny, nz = self._shape
        v = self._lin[idx].astype(np.int64)
        xyz = np.stack([v % nx, (v // nx) % ny, v // (nx * ny)], axis=1)
        out = np.empty((idx.shape[0], 6), dtype=np.int32)
        lin = self._lin
        for a, delta in enumerate(DELTAS.tolist()):
            t = xyz + np.asarray(delta, dtype=np.int64)
            inside = ((t >= 0) & (t < np.array([nx, ny, nz]))).all(axis=1)
            tv = np.where(inside, t[:, 2] * (nx * ny) + t[:, 1] * nx + t[:, 0], 0)
            tv = tv.astype(lin.dtype)
            j = np.minimum(np.searchsorted(lin, tv), lin.shape[0] - 1)
            out[:, a] = np.where(inside & (lin[j] == tv), j, idx)
        return out

    def room_cells(self, room: int) -> np.ndarray:
        """The free cells of one room, by room *index* (into :attr:`rooms`), ascending.

        From the runs of equal rooms in cell order (one pass over :attr:`room_index`,
        once, then a sort of the runs: a room of a generated grid is a run per row),
        not from a sort of all cells.

        Args:
            room: the room's index, 0..len(rooms)-1.

        Returns:
            int64 [room_sizes[room]] (read-only).

        Raises:
            UnknownPlaceError: ``room`` is not a room index.
        """
        if not _is_int(room) or not 0 <= int(room) < len(self._rooms):
            raise UnknownPlaceError(
                f"room index {room!r} is not in 0..{len(self._rooms) - 1} of world {self._name!r}"
            )
        starts, ends, ptr = self._labelling.room_runs()
        lo, hi = int(ptr[room]), int(ptr[room + 1])
        s, e = starts[lo:hi], ends[lo:hi]
        counts = e - s
        out = np.repeat(s - np.cumsum(counts) + counts, counts) + np.arange(int(counts.sum()))
        out.setflags(write=False)
        return out

    def transition_csr(
        self, slip: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Transitions as CSR over rows ``cell * 6 + action`` (cached per slip).

        Args:
            slip: Slip probability; ``None`` for the world's own.

        Returns:
            ``(indptr int64 [6n+1], indices int32, probs float64)``, read-only.
        """
        s = self._slip if slip is None else self._check_slip(slip)
        if s not in self._csr:
            arrays = dynamics.transition_csr(self.successor_table(), s)
            for a in arrays:
                a.setflags(write=False)
            self._csr[s] = arrays
        return self._csr[s]

    def reachable(self) -> np.ndarray:
        """The free cells reachable from the start: bool [n_cells], cached."""
        if self._reach is None:
            r = dynamics.reachable(self.successor_table(), self._start_index)
            r.setflags(write=False)
            self._reach = r
        return self._reach

    def to_mdp(self, slip: float | None = None) -> MDP:
        """The level-0 MDP in the Rust core's form (cached per slip).

        Args:
            slip: Slip probability; ``None`` for the world's own.

        Returns:
            An :class:`apmdp.MDP` over the free-cell indices, 6 actions per state.
        """
        from apmdp.mdp import MDP

        s = self._slip if slip is None else self._check_slip(slip)
        if s not in self._mdp:
            if s == 0.0:
                self._mdp[s] = MDP.from_successors(self.successor_table())
            else:
                indptr, indices, probs = self.transition_csr(s)
                state_ptr = np.arange(0, 6 * self.n_cells + 1, 6, dtype=np.int64)
                self._mdp[s] = MDP(state_ptr, indptr, indices, probs)
        return self._mdp[s]

    # ----------------------------------------------------------------- hierarchy

    @property
    def hierarchy(self) -> Hierarchy:
        """The chain of partitions (rooms, floors), their block graphs and the level rule.

        Built on first use and kept; :meth:`room_graph`, :meth:`floor_graph` and
        :meth:`level` are views of it.
        """
        if self._hierarchy is not None:
            return self._hierarchy
        with _HIERARCHY_LOCK:  # two threads asking at once build it once
            if self._hierarchy is None:
                self._hierarchy = self._build_hierarchy()
        return self._hierarchy

    def _build_hierarchy(self) -> Hierarchy:
        """The hierarchy, reading the moves in chunks through a weak reference.

        World._successor_rows gives slices of the successor table when it is built, else
        reads a few z-layers at a time, so the block graphs need no world-sized table;
        whoever keeps the hierarchy (a planner's cache) does not keep the world alive.
        """
        rows = weakref.WeakMethod(self._successor_rows)

        def moves(lo: int, hi: int) -> np.ndarray:
            method = rows()
            if method is None:
                raise WorldError("the world of this hierarchy is gone")
            return method(lo, hi)

        return Hierarchy(
            moves,
            [
                (self._rooms, self._room_index, self._room_sizes),
                (self._floors, self._floor_index, self._floor_sizes),
            ],
        )

    def room_graph(self) -> BlockGraph:
        """Adjacency of rooms (horizontal neighbours and vertical openings), cached."""
        return self.hierarchy.graph(1)

    def floor_graph(self) -> BlockGraph:
        """Adjacency of floors (connected by some move), cached."""
        return self.hierarchy.graph(2)

    # ----------------------------------------------------------------- propositions

    @property
    def propositions(self) -> PropositionSet:
        """Every proposition name (places, rooms, floors, cells), resolved on demand."""
        return PropositionSet(self)

    def _resolve(self, name: str) -> tuple[str, Any] | None:
        return self._labelling.resolve(name)

    def check_propositions(self, names: Iterable[str]) -> None:
        """Check that every name is a proposition of this world.

        Raises:
            UnknownPropositionError: Naming the first unknown name and listing the known ones.
            WorldError: ``names`` is neither a name nor an iterable of names.
        """
        self._labelling.check(_names(names, "names"))

    def mask(self, prop: str) -> np.ndarray:
        """Where a proposition holds: bool [n_cells].

        Raises:
            UnknownPropositionError: If the world has no such proposition.
        """
        return self._labelling.mask(prop)

    def label(self, cell: Sequence[int]) -> frozenset[str]:
        """The set of propositions true in a free cell."""
        return self._labelling.label(self.index_of(cell))

    def holds_at(self, prop: str, indices: object) -> np.ndarray:
        """Where a proposition holds among some free cells: bool [k], ``prop in label(c)``.

        Like ``mask(prop)[indices]`` without the world-sized mask (O(k)).

        Args:
            prop: a proposition name.
            indices: free-cell indices, an integer array-like of shape [k].

        Raises:
            UnknownPropositionError: If the world has no such proposition.
            CellError: An index is not in 0..n_cells-1.
        """
        if isinstance(indices, np.ndarray) and indices.dtype == np.int64 and indices.ndim == 1:
            idx = indices  # as cell_indices gives them: no copy
        else:
            idx = as_int_array(indices, "indices").reshape(-1).astype(np.int64)
        if idx.size and not (idx.min() >= 0 and idx.max() < self.n_cells):
            bad = int(idx[(idx < 0) | (idx >= self.n_cells)][0])
            raise CellError(f"cell index {bad} is not in 0..{self.n_cells - 1}")
        return self._labelling.holds_at(prop, idx)

    def level(self, name: str) -> int:
        """The level of a proposition: the highest level whose blocks determine its truth.

        0 (cells), 1 (rooms) or 2 (floors); computed from where the proposition holds.

        Raises:
            UnknownPropositionError: If the world has no such proposition.
        """
        return self._labelling.level(name)

    def letters(self, props: Iterable[str]) -> tuple[list[frozenset[str]], np.ndarray]:
        """The alphabet of a task: the distinct label sets of the cells projected on ``props``.

        Args:
            props: Proposition names (duplicates ignored).

        Returns:
            ``(letters, letter_of_cell)``: letters numbered by first occurrence in cell order,
            and int32 [n_cells] (read-only) the letter id of every cell. Cached.

        Raises:
            UnknownPropositionError: If a name is not a proposition of this world.
            WorldError: ``props`` is neither a name nor an iterable of names.
        """
        return self._labelling.letters(_names(props, "props"))

    def letter_layout(self, props: Iterable[str]) -> LetterLayout:
        """A task's letters per room and exceptional cell, without a pass over the cells.

        The same labelling as :meth:`letters` (same letters, same numbering): the letter
        of cell ``i`` is ``layout.room_letter[room_index[i]]`` unless ``i`` is one of
        ``layout.cells`` (the cells named by cell propositions and places' cells). What
        the abstract levels need: the letters of every room and floor, in O(rooms).

        Args:
            props: Proposition names (duplicates ignored), at most 64.

        Returns:
            The :class:`~apmdp.env.labels.LetterLayout` (cached).

        Raises:
            UnknownPropositionError: If a name is not a proposition of this world.
            InvalidArgumentError: More than 64 distinct propositions.
            WorldError: ``props`` is neither a name nor an iterable of names.
        """
        return self._labelling.layout(_names(props, "props"))

    # ----------------------------------------------------------------- export, files

    def to_prism(self, *, slip: float | None = None, cell_labels: bool = True) -> str:
        """The labelled level-0 MDP as a PRISM program (see :mod:`apmdp.env.prism`)."""
        from apmdp.env.prism import world_to_prism

        return world_to_prism(self, slip=slip, cell_labels=cell_labels)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the world to a ``.toml`` or ``.json`` world file (atomically)."""
        from apmdp.env.files import save_world

        save_world(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> World:
        """Read a world file (``.toml`` or ``.json``; see :mod:`apmdp.env.files`)."""
        from apmdp.env.files import load_world

        return load_world(path)

    # ----------------------------------------------------------------- dunder

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, World):
            return NotImplemented
        return (
            self._name == other._name
            and self._shape == other._shape
            and self._start == other._start
            and self._slip == other._slip
            and self._places == other._places
            and np.array_equal(self._lin, other._lin)
            and np.array_equal(self._room_index, other._room_index)
            and self._rooms == other._rooms
            and self._floors == other._floors
            and np.array_equal(self._room_floor, other._room_floor)
        )

    def __hash__(self) -> int:
        return hash((self._name, self._shape, self.n_cells, self._start))

    def __repr__(self) -> str:
        return (
            f"World({self._name!r}, shape={self._shape}, cells={self.n_cells}, "
            f"rooms={len(self._rooms)}, floors={len(self._floors)}, start={self._start})"
        )
