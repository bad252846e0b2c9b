"""Labelling: the set of all proposition names of a world and the alphabet of letters.

A *letter* is the set of propositions (from a chosen list) true in a cell. The distinct
letters that cells actually have form the alphabet of a task's planning automaton (the
paper's "remove contradictions", done exactly).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence, Set
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp.env.places import Place, parse_canonical
from apmdp.errors import CellError, UnknownPropositionError

if TYPE_CHECKING:
    from apmdp.env.world import World

__all__ = ["Labelling", "PropositionSet", "letters_from_masks"]

_LETTER_CACHE = 16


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
        self._letters: dict[tuple[str, ...], tuple[list[frozenset[str]], np.ndarray]] = {}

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

    def letters(self, props: Iterable[str]) -> tuple[list[frozenset[str]], np.ndarray]:
        """Distinct letters over ``props`` and the letter of every cell (cached)."""
        names = tuple(dict.fromkeys([props] if isinstance(props, str) else props))
        self.check(names)
        key = tuple(sorted(names))
        if key not in self._letters:
            if len(self._letters) >= _LETTER_CACHE:
                self._letters.pop(next(iter(self._letters)))
            self._letters[key] = letters_from_masks(key, self.mask, self._w.n_cells)
        letters, ids = self._letters[key]
        return list(letters), ids
