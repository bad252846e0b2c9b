"""Labelling: the set of all proposition names of a world and the alphabet of letters.

A *letter* is the set of propositions (from a chosen list) true in a cell. The distinct
letters that cells actually have form the alphabet of a task's planning automaton (the
paper's "remove contradictions", done exactly).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Sequence, Set
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp.env.places import Place, parse_canonical
from apmdp.errors import CellError, UnknownPropositionError

if TYPE_CHECKING:
    from apmdp.env.world import World

__all__ = ["Labelling", "LetterLayout", "PropositionSet", "letters_from_masks"]

#: Most labellings kept per world (least recently used dropped first) ...
_LETTER_CACHE = 16
#: ... and the most bytes of ``letter_of_cell`` arrays they may hold together (at least
#: two labellings are always kept: a 10^8-cell world's labelling is 400 MB).
_LETTER_CACHE_BYTES = 1 << 27
#: Most propositions of the per-room path of :meth:`Labelling.layout` (one 64-bit code).
_LAYOUT_PROPS = 64


@dataclass(frozen=True, eq=False)
class LetterLayout:
    """A task's letters over a world, per room plus the cells that differ from their room.

    Every proposition is a union of rooms, floors and cells, so a cell's letter is its
    room's letter unless the cell is one of the few named by a cell proposition (or a
    place's cells). This is the labelling without a pass over the cells: the letter of
    cell ``i`` is ``cell_letters[j]`` when ``cells[j] == i``, else
    ``room_letter[room_index[i]]``.

    Attributes:
        letters: the distinct letters, numbered by first occurrence in cell order (as
            :meth:`World.letters <apmdp.env.world.World.letters>`).
        room_letter: int32 [len(rooms)] (read-only): the letter of the room's cells other
            than ``cells``; -1 for a room all of whose cells are in ``cells``.
        cells: int64 [k] (read-only, sorted): the cells whose letter may differ from their
            room's.
        cell_letters: int32 [k] (read-only): their letters.
    """

    letters: tuple[frozenset[str], ...]
    room_letter: np.ndarray
    cells: np.ndarray
    cell_letters: np.ndarray

    def letter_of(self, cells: np.ndarray, room_index: np.ndarray) -> np.ndarray:
        """int32 letters of some cells (``room_index``: the world's, or those cells' rooms).

        Args:
            cells: int free-cell indices.
            room_index: the world's ``room_index`` (indexed by ``cells``).

        Returns:
            int32 array shaped like ``cells``.
        """
        cells = np.asarray(cells)
        out = self.room_letter[room_index[cells]]
        if self.cells.size:
            pos = np.minimum(np.searchsorted(self.cells, cells), self.cells.size - 1)
            hit = self.cells[pos] == cells
            out = np.where(hit, self.cell_letters[pos], out).astype(np.int32)
        return out


class PropositionSet(Set[str]):
    """All proposition names of a world, resolved on demand (cell names are not stored).

    Iteration order: the named places (sorted), ``room_N`` by room number, ``floor_N`` by
    floor number, then ``cell_X_Y_Z`` in the world's cell order.
    """

    def __init__(self, world: World) -> None:
        self._world = world

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._world._resolve(name) is not None

    def __len__(self) -> int:
        w = self._world
        return len(w.places) + len(w.rooms) + len(w.floors) + w.n_cells

    def __iter__(self) -> Iterator[str]:
        w = self._world
        yield from sorted(w.places)
        yield from (f"room_{r}" for r in w.rooms)
        yield from (f"floor_{f}" for f in w.floors)
        chunk = 1 << 16
        for lo in range(0, w.n_cells, chunk):
            cells = w.free_cells(lo, min(lo + chunk, w.n_cells))
            yield from (f"cell_{x}_{y}_{z}" for x, y, z in cells.tolist())

    def __repr__(self) -> str:
        w = self._world
        return (
            f"<PropositionSet of {w.name!r}: {len(w.places)} places, {len(w.rooms)} rooms, "
            f"{len(w.floors)} floors, {w.n_cells} cells>"
        )


def letters_from_masks(
    props: Sequence[str], mask_of: Callable[[str], np.ndarray], n: int
) -> tuple[list[frozenset[str]], np.ndarray]:
    """Distinct label sets of the cells, projected on ``props``.

    Args:
        props: Distinct proposition names.
        mask_of: Returns the bool [n] mask of a proposition.
        n: Number of free cells.

    Returns:
        ``(letters, letter_of_cell)``: the distinct letters, numbered by first occurrence in
        cell order (letter 0 is the letter of cell 0), and int32 [n] the letter id of each
        cell.
    """
    words = max(1, (len(props) + 63) // 64)
    codes = np.zeros((n, words), dtype=np.uint64)
    for j, p in enumerate(props):
        codes[:, j // 64] |= mask_of(p).astype(np.uint64) << np.uint64(j % 64)
    if words == 1:
        uniq, first, inverse = np.unique(codes[:, 0], return_index=True, return_inverse=True)
        uniq = uniq[:, None]
    else:
        uniq, first, inverse = np.unique(codes, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty(order.shape[0], dtype=np.int32)
    rank[order] = np.arange(order.shape[0], dtype=np.int32)
    letters = []
    for k in order.tolist():
        row = uniq[k]
        letters.append(
            frozenset(p for j, p in enumerate(props) if (int(row[j // 64]) >> (j % 64)) & 1)
        )
    letter_of_cell = rank[inverse].astype(np.int32)
    letter_of_cell.setflags(write=False)
    return letters, letter_of_cell


class Labelling:
    """Proposition names of one world resolved to cells: masks, labels, levels, letters.

    Built by the world; level and letter results are cached here.
    """

    def __init__(self, world: World) -> None:
        self._w = world
        self._room_pos = {r: k for k, r in enumerate(world.rooms)}
        self._floor_pos = {f: k for k, f in enumerate(world.floors)}
        self._place_cells = {
            k: frozenset(world.index_of(c) for c in p.cells) for k, p in world.places.items()
        }
        self._levels: dict[str, int] = {}
        self._layouts: OrderedDict[tuple[str, ...], LetterLayout] = OrderedDict()
        self._letters: OrderedDict[tuple[str, ...], tuple[list[frozenset[str]], np.ndarray]]
        self._letters = OrderedDict()
        self._room_first: np.ndarray | None = None
        self._runs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def resolve(self, name: str) -> tuple[str, Any] | None:
        """``("place", Place)``, ``("room", k)``, ``("floor", k)``, ``("cell", i)`` or None."""
        places = self._w.places
        if name in places:
            return "place", places[name]
        parsed = parse_canonical(name)
        if parsed is None:
            return None
        kind, nums = parsed
        if kind == "room":
            k = self._room_pos.get(nums[0])
            return None if k is None else ("room", k)
        if kind == "floor":
            k = self._floor_pos.get(nums[0])
            return None if k is None else ("floor", k)
        if not self._w.is_free(nums):
            return None
        return "cell", self._w.index_of(nums)

    def unknown(self, name: object) -> UnknownPropositionError:
        """The error for a name the world lacks, listing the known names."""
        w = self._w
        detail = ""
        if isinstance(name, str):
            parsed = parse_canonical(name)
            if parsed is not None and parsed[0] == "cell":
                try:
                    w.index_of(parsed[1])
                except CellError as exc:
                    detail = f" ({exc})"
        places = ", ".join(sorted(w.places))
        known = (
            (places + ", " if places else "")
            + f"room_{w.rooms[0]}..room_{w.rooms[-1]}, "
            + f"floor_{w.floors[0]}..floor_{w.floors[-1]}, "
            + "cell_X_Y_Z for free cells"
        )
        return UnknownPropositionError(f"unknown proposition {name!r}{detail}; known: {known}")

    def _get(self, name: object) -> tuple[str, Any]:
        r = self.resolve(name) if isinstance(name, str) else None
        if r is None:
            raise self.unknown(name)
        return r

    def check(self, names: Iterable[str]) -> None:
        """Raise :class:`UnknownPropositionError` for the first name the world lacks."""
        for nm in [names] if isinstance(names, str) else names:
            self._get(nm)

    def mask(self, prop: str) -> np.ndarray:
        """Bool [n] where ``prop`` holds."""
        w = self._w
        kind, v = self._get(prop)
        if kind == "room":
            return w.room_index == v
        if kind == "floor":
            return w.floor_index == v
        m = np.zeros(w.n_cells, dtype=bool)
        if kind == "cell":
            m[v] = True
            return m
        place: Place = v
        if place.rooms:
            sel = np.zeros(len(w.rooms), dtype=bool)
            sel[[self._room_pos[x] for x in place.rooms]] = True
            m |= sel[w.room_index]
        if place.floors:
            sel = np.zeros(len(w.floors), dtype=bool)
            sel[[self._floor_pos[x] for x in place.floors]] = True
            m |= sel[w.floor_index]
        m[list(self._place_cells[prop])] = True
        return m

    def holds_at(self, prop: str, idx: np.ndarray) -> np.ndarray:
        """Bool [k]: whether ``prop`` holds in each free cell ``idx`` (O(k), as :meth:`mask`)."""
        w = self._w
        kind, v = self._get(prop)
        if kind == "room":
            return np.asarray(w.room_index[idx] == v)
        if kind == "floor":
            return np.asarray(w.floor_index[idx] == v)
        if kind == "cell":
            return np.asarray(idx == v)
        place: Place = v
        out = np.isin(idx, list(self._place_cells[prop]))
        if place.rooms:
            out |= np.isin(w.room_index[idx], [self._room_pos[x] for x in place.rooms])
        if place.floors:
            out |= np.isin(w.floor_index[idx], [self._floor_pos[x] for x in place.floors])
        return out

    def label(self, i: int) -> frozenset[str]:
        """The propositions true in free cell ``i``."""
        w = self._w
        x, y, z = w.cell_at(i)
        room = w.rooms[int(w.room_index[i])]
        floor = w.floors[int(w.floor_index[i])]
        out = {f"cell_{x}_{y}_{z}", f"room_{room}", f"floor_{floor}"}
        for nm, p in w.places.items():
            if room in p.rooms or floor in p.floors or i in self._place_cells[nm]:
                out.add(nm)
        return frozenset(out)

    def level(self, name: str) -> int:
        """The highest level whose blocks determine ``name`` (cached)."""
        if name in self._levels:
            return self._levels[name]
        w = self._w
        kind, v = self._get(name)
        if kind == "cell":
            k = int(w.room_index[v])
            lvl = 0 if w.room_sizes[k] > 1 else 1
            if lvl == 1 and w.floor_sizes[w.room_floor_index[k]] == 1:
                lvl = 2
        elif kind == "room":
            lvl = 2 if w.room_sizes[v] == w.floor_sizes[w.room_floor_index[v]] else 1
        elif kind == "floor":
            lvl = 2
        else:
            lvl = w.hierarchy.level_of(self.mask(name))
        if kind != "cell":
            self._levels[name] = lvl
        return lvl

    def _key(self, props: Iterable[str]) -> tuple[str, ...]:
        names = tuple(dict.fromkeys([props] if isinstance(props, str) else props))
        self.check(names)
        return tuple(sorted(names))

    def letters(self, props: Iterable[str]) -> tuple[list[frozenset[str]], np.ndarray]:
        """Distinct letters over ``props`` and the letter of every cell (cached, LRU).

        With at most 64 propositions the cells' letters come from :meth:`layout` (one
        gather over the cells); beyond, from the masks (:func:`letters_from_masks`).
        """
        key = self._key(props)
        hit = self._letters.get(key)
        if hit is None:
            n = self._w.n_cells
            if len(key) <= _LAYOUT_PROPS:
                lay = self._layout(key)
                ids = lay.room_letter[self._w.room_index]
                ids[lay.cells] = lay.cell_letters
                ids.setflags(write=False)
                hit = (list(lay.letters), ids)
            else:
                hit = letters_from_masks(key, self.mask, n)
            self._letters[key] = hit
            budget = max(1, _LETTER_CACHE_BYTES // max(1, 4 * n))
            while len(self._letters) > max(2, min(_LETTER_CACHE, budget)):
                self._letters.popitem(last=False)
        else:
            self._letters.move_to_end(key)
        letters, ids = hit
        return list(letters), ids

    def layout(self, props: Iterable[str]) -> LetterLayout:
        """The letters over ``props`` per room and exceptional cell (cached, LRU).

        Raises:
            UnknownPropositionError: a name the world lacks.
            InvalidArgumentError: more than 64 distinct propositions.
        """
        key = self._key(props)
        if len(key) > _LAYOUT_PROPS:
            from apmdp.errors import InvalidArgumentError

            raise InvalidArgumentError(
                f"a letter layout takes at most {_LAYOUT_PROPS} propositions, got {len(key)}"
            )
        return self._layout(key)

    def _layout(self, key: tuple[str, ...]) -> LetterLayout:
        lay = self._layouts.get(key)
        if lay is not None:
            self._layouts.move_to_end(key)
            return lay
        lay = self._build_layout(key)
        self._layouts[key] = lay
        if len(self._layouts) > 4 * _LETTER_CACHE:
            self._layouts.popitem(last=False)
        return lay

    def room_runs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The runs of equal rooms in cell order, grouped by room (cached).

        Returns:
            ``(starts, ends, ptr)``: int64 run bounds (``ends`` exclusive), sorted by room
            and then by position; room k's runs are ``ptr[k]:ptr[k+1]``.
        """
        if self._runs is None:
            ri = self._w.room_index
            n = ri.shape[0]
            starts = np.flatnonzero(ri[1:] != ri[:-1]) + 1
            starts = np.concatenate([np.zeros(1, dtype=np.int64), starts.astype(np.int64)])
            ends = np.append(starts[1:], n)
            room = ri[starts]
            order = np.argsort(room, kind="stable")
            ptr = np.zeros(len(self._w.rooms) + 1, dtype=np.int64)
            np.cumsum(np.bincount(room, minlength=len(self._w.rooms)), out=ptr[1:])
            runs = (starts[order], ends[order], ptr)
            for a in runs:
                a.setflags(write=False)
            self._runs = runs
        return self._runs

    def room_first(self) -> np.ndarray:
        """int64 [len(rooms)]: the first cell (in index order) of every room (cached)."""
        if self._room_first is None:
            starts, _, ptr = self.room_runs()
            out = starts[ptr[:-1]]
            out.setflags(write=False)
            self._room_first = out
        return self._room_first

    def _build_layout(self, key: tuple[str, ...]) -> LetterLayout:
        """Room codes (one bit per proposition) and the cells named individually."""
        w = self._w
        n_rooms = len(w.rooms)
        room_floor = w.room_floor_index
        code = np.zeros(n_rooms, dtype=np.uint64)
        bits_of: dict[int, int] = {}
        for j, name in enumerate(key):
            bit = np.uint64(1) << np.uint64(j)
            kind, v = self._get(name)
            cells: Iterable[int] = ()
            if kind == "room":
                code[v] |= bit
            elif kind == "floor":
                code[room_floor == v] |= bit
            elif kind == "cell":
                cells = (v,)
            else:
                place: Place = v
                if place.rooms:
                    code[[self._room_pos[x] for x in place.rooms]] |= bit
                if place.floors:
                    on = np.isin(room_floor, [self._floor_pos[x] for x in place.floors])
                    code[on] |= bit
                cells = self._place_cells[name]
            for c in cells:
                bits_of[c] = bits_of.get(c, 0) | (1 << j)
        exc = np.array(sorted(bits_of), dtype=np.int64)
        exc_room = w.room_index[exc].astype(np.int64)
        exc_code = code[exc_room] | np.array([bits_of[c] for c in exc.tolist()], dtype=np.uint64)
        # The first ordinary (not exceptional) cell of every room, -1 for none.
        first = self.room_first().copy()
        exc_set = set(exc.tolist())
        for r in np.unique(exc_room[np.isin(exc, first)]).tolist():
            first[r] = self._first_ordinary(r, exc_set)
        ordinary = first >= 0
        # First occurrence of every code: over the rooms' ordinary cells and the exceptions.
        codes = np.concatenate([code[ordinary], exc_code])
        where = np.concatenate([first[ordinary], exc])
        uniq, inverse = np.unique(codes, return_inverse=True)
        first_of = np.full(uniq.shape[0], np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(first_of, inverse.reshape(-1), where)
        order = np.argsort(first_of, kind="stable")
        rank = np.empty(order.shape[0], dtype=np.int32)
        rank[order] = np.arange(order.shape[0], dtype=np.int32)
        letter_of_code = rank[inverse.reshape(-1)]
        room_letter = np.full(n_rooms, -1, dtype=np.int32)
        room_letter[np.flatnonzero(ordinary)] = letter_of_code[: int(ordinary.sum())]
        cell_letters = np.ascontiguousarray(letter_of_code[int(ordinary.sum()) :], dtype=np.int32)
        letters = tuple(
            frozenset(p for j, p in enumerate(key) if (int(uniq[k]) >> j) & 1)
            for k in order.tolist()
        )
        for a in (room_letter, exc, cell_letters):
            a.setflags(write=False)
        return LetterLayout(letters, room_letter, exc, cell_letters)

    def _first_ordinary(self, room: int, exceptional: set[int]) -> int:
        """The first cell of ``room`` not in ``exceptional`` (-1 if none), by runs of cells."""
        ri = self._w.room_index
        at = int(self.room_first()[room])
        n = ri.shape[0]
        while at < n:
            if int(ri[at]) == room:
                if at not in exceptional:
                    return at
                at += 1
                continue
            # Skip to the room's next run: the next cell of this room after ``at``.
            step = 1 << 12
            while at < n:
                hit = np.flatnonzero(ri[at : at + step] == room)
                if hit.size:
                    at += int(hit[0])
                    break
                at += step
                step = min(step * 2, 1 << 24)
        return -1
