"""Guards: the cell sets of AP-MDP's sub-problems, answered per block where they can be.

A sub-problem's goal and stay are sets of cells. Every such set is a :class:`Guard`: it
says whether a level's blocks determine it, its value on each block, which blocks it
touches, and (for a level-0 solve only) its mask over every cell. There are two kinds:

- :class:`LetterGuard`: the cells whose letter is in a set of letters (an automaton
  guard), optionally restricted to some blocks of one level. Its questions are answered
  from which letters occur in which blocks (:class:`LetterBlocks`), without a pass over
  the cells, and its membership at a few cells from the labelling's
  :class:`~apmdp.plan.letters.CellLetters` (no world-sized array on large worlds); only
  its :attr:`~LetterGuard.mask` looks at every cell, built on first use.
- :class:`MaskGuard`: an explicit bool mask over the cells (a hand-off restricted to the
  cells from which a path can be completed; the alphabet too large for bit sets).

Both hold their hierarchy; no method takes it again.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np

from apmdp.env.hierarchy import Hierarchy
from apmdp.env.labels import LetterLayout
from apmdp.plan.letters import CellLetters

__all__ = [
    "DERIVED_BYTES",
    "KEPT_MASK_CELLS",
    "LRU",
    "MAX_BIT_LETTERS",
    "MAX_DERIVED",
    "Guard",
    "LetterBlocks",
    "LetterGuard",
    "MaskGuard",
    "letter_blocks",
    "letter_blocks_of_layout",
]

#: Largest alphabet :class:`LetterBlocks` handles (letters as bits of an int64).
MAX_BIT_LETTERS = 62
#: Largest world whose cell masks a :class:`LetterGuard` keeps once built (1 MB).
KEPT_MASK_CELLS = 1 << 20
#: What a :class:`LetterGuard` keeps of what the level solver derives from it
#: (:attr:`LetterGuard.derived`): entries, and bytes of their arrays (as estimated).
MAX_DERIVED = 1024
DERIVED_BYTES = 1 << 24
#: The mixed blocks per (level, bit set) a guard and its restrictions share: entries, bytes.
MAX_MIXED = 256
MIXED_BYTES = 1 << 24


K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRU(Generic[K, V]):
    """A least-recently-used cache bounded by its entries and by a size summed over them.

    Values are never ``None`` (a lookup's miss). Safe to share between threads: a lookup
    of a kept entry takes no lock (one dict read and one move to the end, each a single
    step under the GIL; an entry evicted by another thread in between is simply not
    moved), while every insertion and eviction is made under ``lock``, so :attr:`size` is
    always the sum over the entries kept. An entry's size is given when it is put and
    kept with it.

    Args:
        max_entries: the most entries kept (``None``: no bound by count).
        max_size: the most size summed over the entries (``None``: no bound by size).
        keep: entries kept whatever their size (the most recent ones); with ``keep=0`` an
            entry larger than ``max_size`` on its own is not kept at all.
        lock: the lock its insertions and evictions take (default: its own; a planning
            context gives all its caches one).
    """

    __slots__ = ("_data", "_sizes", "keep", "lock", "max_entries", "max_size", "size")

    def __init__(
        self,
        max_entries: int | None = None,
        max_size: int | None = None,
        *,
        keep: int = 1,
        lock: threading.Lock | None = None,
    ) -> None:
        self._data: OrderedDict[K, V] = OrderedDict()
        self._sizes: dict[K, int] = {}
        self.max_entries = max_entries
        self.max_size = max_size
        self.keep = keep
        self.lock = threading.Lock() if lock is None else lock
        self.size = 0

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def values(self) -> Iterator[V]:
        """The entries' values, least recently used first (a snapshot)."""
        return iter(list(self._data.values()))

    def get(self, key: K) -> V | None:
        """The entry of ``key`` (now the most recently used), or ``None``."""
        got = self._data.get(key)
        if got is not None:
            try:  # noqa: SIM105 (a hot path: cheaper than contextlib.suppress)
                self._data.move_to_end(key)
            except KeyError:  # evicted by another thread meanwhile: still a valid answer
                pass
        return got

    def put(self, key: K, value: V, size: int = 0, *, replace: bool = False) -> V:
        """Keep ``value`` for ``key`` (evicting the least recently used past the bounds).

        Returns the value kept for ``key``: an entry another thread put first wins
        (unless ``replace``), so threads that built the same entry share one.
        """
        with self.lock:
            old = self._data.get(key)
            if old is not None:
                if not replace:
                    self._data.move_to_end(key)
                    return old
                del self._data[key]
                self.size -= self._sizes.pop(key)
            if self.keep == 0 and self.max_size is not None and size > self.max_size:
                return value
            self._data[key] = value
            self._sizes[key] = size
            self.size += size
            data = self._data
            while len(data) > self.keep and (
                (self.max_entries is not None and len(data) > self.max_entries)
                or (self.max_size is not None and self.size > self.max_size)
            ):
                gone, _ = data.popitem(last=False)
                self.size -= self._sizes.pop(gone)
        return value

    def clear(self) -> None:
        """Drop every entry."""
        with self.lock:
            self._data.clear()
            self._sizes.clear()
            self.size = 0


def _key(mask: np.ndarray) -> bytes:
    return np.packbits(mask).tobytes()


@dataclass(frozen=True)
class LetterBlocks:
    """Which letters occur in which blocks, for one labelling of the cells by letters.

    A guard (a set of letters) as a cell set is then answered per block without looking
    at the cells: a level determines it iff no block holds letters both in and out of it.

    Attributes:
        n_letters: the number of letters (at most :data:`MAX_BIT_LETTERS`).
        bits: per level ``L >= 1`` (index ``L``), int64[n_blocks]: bit ``a`` of block b
            is set iff some cell of b has letter ``a`` (``bits[0]`` is ``None``).
        patterns: per level, the distinct values of ``bits`` (few: blocks alike share one).
        rep_letter: per level, int32[n_blocks], the letter of each block's representative.
    """

    n_letters: int
    bits: list[np.ndarray | None]
    patterns: list[tuple[int, ...]]
    rep_letter: list[np.ndarray | None]

    def determines(self, level: int, guard: int) -> bool:
        """Whether ``level`` determines the cells whose letter is in ``guard`` (a bit set)."""
        if level == 0:
            return True
        return all(p & guard == 0 or p & ~guard == 0 for p in self.patterns[level])


def letter_blocks(h: Hierarchy, letter_of_cell: np.ndarray, n_letters: int) -> LetterBlocks:
    """The letters of every block of every level for one cell labelling (one pass).

    Args:
        h: the world's hierarchy.
        letter_of_cell: int [n_cells], the letter of every cell.
        n_letters: the number of letters (at most :data:`MAX_BIT_LETTERS`).
    """
    g1 = h.graph(1)
    pair = g1.block_of_cell.astype(np.int64) * n_letters + letter_of_cell
    present = np.zeros(g1.n_blocks * n_letters, dtype=bool)
    present[pair] = True
    del pair
    weights = np.left_shift(np.int64(1), np.arange(n_letters, dtype=np.int64))
    rows = present.reshape(g1.n_blocks, n_letters)
    bits1 = np.bitwise_or.reduce(np.where(rows, weights, 0), axis=1).astype(np.int64)
    return _letter_blocks(h, n_letters, bits1, lambda rep: letter_of_cell[rep])


def letter_blocks_of_layout(h: Hierarchy, layout: LetterLayout) -> LetterBlocks:
    """:func:`letter_blocks` from a world's letter layout: no pass over the cells.

    A room holds its ordinary cells' letter (``room_letter``) and the letters of its
    exceptional cells; the representatives' letters are read off the layout. The result
    equals :func:`letter_blocks` on the labelling the layout describes.

    Args:
        h: the world's hierarchy.
        layout: the labelling as ``world.letter_layout(props)`` gives it.
    """
    n_letters = len(layout.letters)
    g1 = h.graph(1)
    room_letter = layout.room_letter.astype(np.int64)
    bits1 = np.where(room_letter >= 0, np.left_shift(np.int64(1), np.maximum(room_letter, 0)), 0)
    bits1 = bits1.astype(np.int64)
    if layout.cells.size:
        rooms = g1.block_of_cell[layout.cells]
        np.bitwise_or.at(
            bits1, rooms, np.left_shift(np.int64(1), layout.cell_letters.astype(np.int64))
        )
    return _letter_blocks(h, n_letters, bits1, lambda rep: layout.letter_of(rep, g1.block_of_cell))


def _letter_blocks(
    h: Hierarchy, n_letters: int, bits1: np.ndarray, letter_at: Callable[[np.ndarray], np.ndarray]
) -> LetterBlocks:
    """The :class:`LetterBlocks` of the rooms' letters ``bits1`` (higher levels by OR)."""
    bits: list[np.ndarray | None] = [None, bits1]
    for level in range(2, h.top + 1):
        parent = h.graph(level - 1).parent
        prev = bits[level - 1]
        assert parent is not None and prev is not None
        up = np.zeros(h.n_blocks(level), dtype=np.int64)
        np.bitwise_or.at(up, parent, prev)
        bits.append(up)
    patterns: list[tuple[int, ...]] = [()]
    rep_letter: list[np.ndarray | None] = [None]
    for level in range(1, h.top + 1):
        b = bits[level]
        assert b is not None
        patterns.append(tuple(int(v) for v in np.unique(b)))
        rep_letter.append(np.ascontiguousarray(letter_at(h.graph(level).representative)))
    return LetterBlocks(int(n_letters), bits, patterns, rep_letter)


class Guard(Protocol):
    """A set of cells as the level solver asks about it (answers kept per level)."""

    @property
    def key(self) -> Hashable:
        """A memo key, equal for equal descriptions."""
        ...

    @property
    def mask(self) -> np.ndarray:
        """The set over every cell, bool [n_cells] (level-0 solves only)."""
        ...

    def has(self, cell: int) -> bool:
        """Whether ``cell`` is in the set."""
        ...

    def at(self, cells: np.ndarray) -> np.ndarray:
        """Membership of each of ``cells``."""
        ...

    def nonempty(self) -> bool:
        """Whether some cell is in the set."""
        ...

    def determines(self, level: int) -> bool:
        """Whether the blocks of ``level`` determine the set."""
        ...

    def blocks(self, level: int) -> np.ndarray:
        """The set's value on each block of ``level`` (at the block's representative)."""
        ...

    def any_blocks(self, level: int) -> np.ndarray:
        """The blocks of ``level`` that hold at least one cell of the set."""
        ...


class MaskGuard:
    """A set of cells given as a bool mask over every cell.

    Args:
        h: the world's hierarchy.
        mask: bool [n_cells].
    """

    __slots__ = ("_any", "_blocks", "_det", "_key", "h", "mask")

    def __init__(self, h: Hierarchy, mask: np.ndarray) -> None:
        self.h = h
        self.mask = mask
        self._key: bytes | None = None
        self._det: dict[int, bool] = {}
        self._blocks: dict[int, np.ndarray] = {}
        self._any: dict[int, np.ndarray] = {}

    @property
    def key(self) -> bytes:
        """The mask's bits."""
        if self._key is None:
            self._key = _key(self.mask)
        return self._key

    def has(self, cell: int) -> bool:
        """Whether ``cell`` is in the set."""
        return bool(self.mask[cell])

    def at(self, cells: np.ndarray) -> np.ndarray:
        """Membership of each of ``cells``."""
        return self.mask[cells]

    def nonempty(self) -> bool:
        """Whether some cell is in the set."""
        return bool(self.mask.any())

    def determines(self, level: int) -> bool:
        """Whether the blocks of ``level`` determine the set (one pass over the cells)."""
        got = self._det.get(level)
        if got is None:
            got = self._det[level] = self.h.determines(level, self.mask)
        return got

    def blocks(self, level: int) -> np.ndarray:
        """The set's value on each block of ``level`` (at the block's representative)."""
        got = self._blocks.get(level)
        if got is None:
            got = self._blocks[level] = self.mask[self.h.graph(level).representative]
        return got

    def any_blocks(self, level: int) -> np.ndarray:
        """The blocks of ``level`` that hold at least one cell of the set."""
        got = self._any.get(level)
        if got is None:
            boc = self.h.block_of_cell(level)
            got = np.bincount(boc[self.mask], minlength=self.h.n_blocks(level)) > 0
            self._any[level] = got
        return got


class LetterGuard:
    """The cells whose letter is in a set of letters, optionally within some blocks.

    Whether a level up to the restriction's determines the set, its value per block and
    its blocks are read off the blocks' letters without a pass over the cells, and the
    mask over every cell is built only if a level-0 solve needs it.

    Args:
        h: the world's hierarchy.
        letters: bool [n_letters], the letters of the set.
        cells: the labelling (the letter of each cell; it holds no world-sized array on
            large worlds, so a guard kept in a cache keeps none alive).
        lb: the blocks' letters of that labelling.
        within: ``(level, block mask)``: only the cells of those blocks of ``level``.
        bits: ``letters`` as a bit set (computed when not given).
        lock: the lock of its caches' insertions (a planning context gives its own).

    A guard refers to no other guard (what it shares with its restrictions is a cache of
    blocks' letters, not the guard), so a dropped guard is freed at once, without the
    cycle collector.
    """

    __slots__ = (
        "_any",
        "_blocks",
        "_det",
        "_inside_at",
        "_key",
        "_mask",
        "_mixed",
        "bits",
        "cells",
        "derived",
        "h",
        "lb",
        "letters",
        "within",
    )

    def __init__(
        self,
        h: Hierarchy,
        letters: np.ndarray,
        cells: CellLetters,
        lb: LetterBlocks,
        *,
        within: tuple[int, np.ndarray] | None = None,
        bits: int | None = None,
        lock: threading.Lock | None = None,
    ) -> None:
        self.h = h
        self.letters = letters
        self.cells = cells
        self.lb = lb
        self.within = within
        if bits is None:
            bits = sum(1 << i for i, v in enumerate(letters.tolist()) if v)
        self.bits = bits
        self._mask: np.ndarray | None = None
        self._key: Hashable = None
        self._det: dict[int, bool] = {}
        self._blocks: dict[int, np.ndarray] = {}
        self._any: dict[int, np.ndarray] = {}
        self._inside_at: dict[int, np.ndarray] = {} if within is None else {within[0]: within[1]}
        lock = threading.Lock() if lock is None else lock
        #: The mixed blocks by (level, bits), shared with the guard's restrictions.
        self._mixed: LRU[tuple[int, int], np.ndarray] = LRU(MAX_MIXED, MIXED_BYTES, lock=lock)
        #: What the level solver derives from this guard and another (by the other's key),
        #: with its arrays' bytes: kept with the guard, which the planning context shares
        #: between calls (LRU, :data:`MAX_DERIVED` entries, :data:`DERIVED_BYTES` bytes).
        self.derived: LRU[Hashable, object] = LRU(MAX_DERIVED, DERIVED_BYTES, lock=lock)

    @property
    def unrestricted(self) -> bool:
        """Whether the set is a plain guard (no restriction to blocks)."""
        return self.within is None

    def restricted(
        self,
        level: int,
        blocks: np.ndarray,
        letters: np.ndarray,
        below: np.ndarray | None = None,
    ) -> LetterGuard:
        """Cells of ``blocks`` (over ``level``) with a letter in ``letters``.

        The new set uses this guard's labelling; ``below``, when given, is ``blocks`` as a
        mask over the blocks of ``level - 1``.
        """
        assert self.within is None
        g = LetterGuard(
            self.h, letters, self.cells, self.lb, within=(level, blocks), lock=self.derived.lock
        )
        g._mixed = self._mixed
        if below is not None:
            g._inside_at[level - 1] = below
        return g

    def _mixed_blocks(self, level: int, bits: int) -> np.ndarray:
        """The blocks of ``level`` with letters both in and out of ``bits`` (cached)."""
        key = (level, bits)
        got = self._mixed.get(key)
        if got is None:
            b = self.lb.bits[level]
            assert b is not None
            got = ((b & bits) != 0) & ((b & ~bits) != 0)
            got = self._mixed.put(key, got, got.nbytes)
        return got

    def _inside(self, level: int) -> np.ndarray | None:
        """The restriction as a mask over the blocks of ``level`` (<= its own level)."""
        if self.within is None:
            return None
        got = self._inside_at.get(level)
        if got is None:
            wl, wm = self.within
            got = self._inside_at[level] = wm[self.h.ancestors(level, wl)]
        return got

    def _above(self, level: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Per block of ``level``: whether all / some of its cells are in a pure block set.

        A pure block set has every letter and a restriction to blocks of a level below
        ``level``; ``None`` for any other set.
        """
        if self.within is None or level <= self.within[0]:
            return None
        if self.bits != (1 << self.lb.n_letters) - 1:
            return None
        wl, wm = self.within
        anc = self.h.ancestors(wl, level)
        n = self.h.n_blocks(level)
        every, some = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        np.logical_and.at(every, anc, wm)
        np.logical_or.at(some, anc, wm)
        return every, some

    def _block_level(self, level: int) -> bool:
        """Whether ``level``'s questions can be answered from the blocks' letters."""
        return level >= 1 and (self.within is None or level <= self.within[0])

    @property
    def mask(self) -> np.ndarray:
        """The set over every cell, bool [n_cells] (built on first use).

        Kept with the guard up to :data:`KEPT_MASK_CELLS` cells (a guard may be shared
        by many planning calls); beyond, built again for each level-0 solve that asks.
        """
        if self._mask is not None:
            return self._mask
        m = self.letters[self.cells.full()]
        if self.within is not None:
            m &= self.within[1][self.h.block_of_cell(self.within[0])]
        if m.shape[0] <= KEPT_MASK_CELLS:
            self._mask = m
        return m

    def has(self, cell: int) -> bool:
        """Whether ``cell`` is in the set."""
        if not self.letters[self.cells.of(cell)]:
            return False
        if self.within is None:
            return True
        return bool(self.within[1][self.h.block_of_cell(self.within[0])[cell]])

    def at(self, cells: np.ndarray) -> np.ndarray:
        """Membership of each of ``cells``."""
        got = self.letters[self.cells.at(cells)]
        if self.within is not None:
            got &= self.within[1][self.h.block_of_cell(self.within[0])[cells]]
        return got

    def nonempty(self) -> bool:
        """Whether some cell is in the set."""
        if self.within is None:
            return any(p & self.bits for p in self.lb.patterns[1])
        return bool(self.any_blocks(self.within[0]).any())

    @property
    def key(self) -> Hashable:
        """``("g", bits)``, with the restriction's level and blocks when restricted."""
        if self._key is None:
            if self.within is None:
                self._key = ("g", self.bits)
            else:
                self._key = ("g", self.bits, self.within[0], _key(self.within[1]))
        return self._key

    def determines(self, level: int) -> bool:
        """Whether the blocks of ``level`` determine the set."""
        got = self._det.get(level)
        if got is None:
            if level == 0:
                got = True
            elif self._block_level(level):
                inside = self._inside(level)
                if inside is None:
                    got = self.lb.determines(level, self.bits)
                else:
                    mixed = self._mixed_blocks(level, self.bits)
                    got = not bool((mixed & inside).any())
            elif (above := self._above(level)) is not None:
                got = bool(np.array_equal(above[0], above[1]))
            else:
                got = self.h.determines(level, self.mask)
            self._det[level] = got
        return got

    def blocks(self, level: int) -> np.ndarray:
        """The set's value on each block of ``level`` (at the block's representative)."""
        got = self._blocks.get(level)
        if got is None:
            if self._block_level(level):
                rep = self.lb.rep_letter[level]
                assert rep is not None
                got = self.letters[rep]
                inside = self._inside(level)
                if inside is not None:
                    got = got & inside
            elif (above := self._above(level)) is not None and self.determines(level):
                got = above[1]
            else:
                got = self.mask[self.h.graph(level).representative]
            self._blocks[level] = got
        return got

    def any_blocks(self, level: int) -> np.ndarray:
        """The blocks of ``level`` that hold at least one cell of the set."""
        got = self._any.get(level)
        if got is None:
            if self._block_level(level):
                bits = self.lb.bits[level]
                assert bits is not None
                got = (bits & self.bits) != 0
                inside = self._inside(level)
                if inside is not None:
                    got &= inside
            elif (above := self._above(level)) is not None:
                got = above[1]
            else:
                boc = self.h.block_of_cell(level)
                got = np.bincount(boc[self.mask], minlength=self.h.n_blocks(level)) > 0
            self._any[level] = got
        return got
