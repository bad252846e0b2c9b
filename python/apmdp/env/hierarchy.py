"""The world's hierarchy: the chain of partitions, the block graphs and the level rule.

A hierarchy is a chain of partitions of the free cells: level 0 cells, level 1 rooms,
level 2 floors (every room lies on one floor). A set of cells (a proposition, a guard) is
*determined* by a level when it is constant on every block of that level; its level is the
highest level that determines it (the paper's definition). Levels are nested, so a level
that determines a set implies every lower level does.

There is one :class:`Hierarchy` per world (``world.hierarchy``, built on first use) and
one rule for everyone: :meth:`Hierarchy.level_of` (``World.level``, AP-MDP's syntactic
rule over propositions) and :meth:`Hierarchy.highest` (AP-MDP's semantic rule, over
guards that answer ``determines`` per level from their own data).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from apmdp.errors import RoomSplitError, UnknownPlaceError, WorldError

__all__ = ["MOVE_CHUNK", "BlockGraph", "Hierarchy", "Partition", "partition"]

#: Cells whose moves a block graph reads at a time (2^20: 24 MB of successor rows).
MOVE_CHUNK = 1 << 20


@dataclass(frozen=True, eq=False)
class Partition:
    """The chain of partitions of the free cells: rooms (level 1) inside floors (level 2).

    Attributes:
        rooms: Room numbers, sorted.
        floors: Floor numbers, sorted.
        room_index: int32 [n], index into ``rooms`` of each cell's room.
        floor_index: int32 [n], index into ``floors`` of each cell's floor.
        room_floor: int32 [len(rooms)], index into ``floors`` of each room's floor.
        room_sizes: int64 [len(rooms)], cells per room.
        floor_sizes: int64 [len(floors)], cells per floor.
    """

    rooms: tuple[int, ...]
    floors: tuple[int, ...]
    room_index: np.ndarray
    floor_index: np.ndarray
    room_floor: np.ndarray
    room_sizes: np.ndarray
    floor_sizes: np.ndarray


def partition(
    room_of_cell: np.ndarray, floor_of_cell: np.ndarray, where: Callable[[int], object]
) -> Partition:
    """Build the room/floor partitions and check that every room lies on one floor.

    Args:
        room_of_cell: Room number (> 0) of each free cell.
        floor_of_cell: Floor number of each free cell.
        where: The cell (for messages) of a free-cell index.

    Returns:
        The :class:`Partition` (arrays read-only).

    Raises:
        WorldError: A floor number that is not positive.
        RoomSplitError: A room with cells on two floors.
    """
    n = room_of_cell.shape[0]
    top = int(room_of_cell.max())
    if top <= 4 * n + 1024:
        present = np.bincount(room_of_cell, minlength=top + 1) > 0
        room_numbers = np.flatnonzero(present)
        lookup = np.cumsum(present, dtype=np.int64) - 1
        room_index = lookup[room_of_cell].astype(np.int32)
    else:
        room_numbers, inverse = np.unique(room_of_cell, return_inverse=True)
        room_index = inverse.reshape(-1).astype(np.int32)
    rooms = tuple(int(r) for r in room_numbers)
    bad = np.flatnonzero(floor_of_cell <= 0)
    if bad.size:
        raise WorldError(
            f"free cell {where(int(bad[0]))} has floor {int(floor_of_cell[bad[0]])}; "
            "floor numbers must be positive"
        )
    rep = np.empty(len(rooms), dtype=np.int64)
    rep[room_index] = np.arange(n, dtype=np.int64)  # some cell of every room
    floor_of_room = floor_of_cell[rep]
    split = np.flatnonzero(floor_of_cell != floor_of_room[room_index])
    if split.size:
        r = int(room_index[split[0]])
        on = ", ".join(str(int(f)) for f in np.unique(floor_of_cell[room_index == r]))
        raise RoomSplitError(
            f"room {rooms[r]} is split across floors {on} (e.g. cell {where(int(split[0]))})"
        )
    floor_numbers, room_floor = np.unique(floor_of_room, return_inverse=True)
    room_floor = room_floor.reshape(-1).astype(np.int32)
    floor_index = room_floor[room_index]
    out = Partition(
        rooms=rooms,
        floors=tuple(int(f) for f in floor_numbers),
        room_index=room_index,
        floor_index=floor_index,
        room_floor=room_floor,
        room_sizes=np.bincount(room_index, minlength=len(rooms)),
        floor_sizes=np.bincount(floor_index, minlength=floor_numbers.shape[0]),
    )
    for a in (out.room_index, out.floor_index, out.room_floor, out.room_sizes, out.floor_sizes):
        a.setflags(write=False)
    return out


class BlockGraph:
    """The blocks of one level (rooms or floors), their adjacency and boundary cells.

    Block A is adjacent to block B when some action moves a cell of A into B (horizontal
    neighbours, or a vertical opening such as the shaft). The relation is symmetric, since
    moves between free cells are reversible. What depends on the moves is computed on first
    use: the rooms' adjacency from one pass over the moves (in chunks), a higher level's
    from the level below (two blocks are adjacent iff two of their sub-blocks are), the
    boundary cells (the world's API only) from a pass over the moves.

    Blocks are named by *number* in the methods of the world's API (``neighbours``,
    ``adjacent``, ``boundary``, ``pairs``: ``room_N`` / ``floor_N``) and by *index* k
    (``blocks[k]``, the index of ``World.room_index`` / ``floor_index``) in the arrays.

    Attributes:
        level: 1 for rooms, 2 for floors.
        blocks: Block numbers, sorted.
        n_blocks: ``len(blocks)``.
        block_of_cell: int32 [n_cells] (read-only), the block index of every free cell.
        sizes: int64 [n_blocks], cells per block.
        parent: int [n_blocks], the index of the block of the next level up holding each
            block (``None`` at the top level).
    """

    def __init__(
        self,
        level: int,
        blocks: tuple[int, ...],
        block_of_cell: np.ndarray,
        sizes: np.ndarray,
        parent: np.ndarray | None,
        moves: Callable[[int, int], np.ndarray],
        below: BlockGraph | None = None,
    ) -> None:
        self.level = level
        self.blocks = blocks
        self.n_blocks = len(blocks)
        self.block_of_cell = block_of_cell
        self.sizes = sizes
        self.parent = parent
        self._moves = moves
        #: The block graph of the level below (its edges give this level's), if any.
        self.below = below
        self._pos: dict[int, int] | None = None
        self._edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._boundary: tuple[np.ndarray, np.ndarray] | None = None
        self._rep: np.ndarray | None = None

    # ------------------------------------------------------------------ the planner's view

    @property
    def representative(self) -> np.ndarray:
        """int64 [n_blocks] (read-only): one cell of each block, its lowest index.

        From the level below when there is one (a block's lowest cell is the lowest of
        its sub-blocks': O(blocks)); else in chunks of cells, with no world-sized
        temporary.
        """
        if self._rep is None:
            below = self.below
            if below is not None and below.parent is not None:
                rep = np.full(self.n_blocks, np.iinfo(np.int64).max, dtype=np.int64)
                np.minimum.at(rep, below.parent, below.representative)
            else:
                rep = self._lowest_cells()
            rep.setflags(write=False)
            self._rep = rep
        return self._rep

    def _lowest_cells(self) -> np.ndarray:
        """int64 [n_blocks]: the lowest cell of each block, chunk by chunk of cells."""
        boc = self.block_of_cell
        n = boc.shape[0]
        rep = np.full(self.n_blocks, -1, dtype=np.int64)
        seen = np.full(self.n_blocks, -1, dtype=np.int64)
        for lo in range(0, n, MOVE_CHUNK):
            hi = min(lo + MOVE_CHUNK, n)
            seen.fill(-1)
            # Written from the chunk's highest cell down: its lowest cell of each block stays.
            seen[boc[lo:hi][::-1]] = np.arange(hi - 1, lo - 1, -1, dtype=_index_dtype(n))
            new = (rep < 0) & (seen >= 0)
            rep[new] = seen[new]
        return rep

    def _adjacency(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(edges, table, degree)``, built once from the successor table."""
        if self._edges is None:
            nb = self.n_blocks
            below = self.below
            if below is not None and below.parent is not None:
                # Blocks are adjacent iff two of their sub-blocks are: the level below's
                # edges mapped up (O(edges), no pass over the cells).
                up = below.parent[below.edges.astype(np.int64)]
                up = up[up[:, 0] != up[:, 1]]
                key = np.unique(up[:, 0] * nb + up[:, 1])
            else:
                boc = self.block_of_cell
                keys = []
                for lo, succ in self._chunks():
                    here = boc[lo : lo + succ.shape[0]]
                    for a in range(succ.shape[1]):
                        dst = boc[succ[:, a]]
                        cross = dst != here
                        src = here[cross].astype(np.int64)
                        keys.append(np.unique(src * nb + dst[cross].astype(np.int64)))
                key = np.unique(np.concatenate(keys)) if keys else np.zeros(0, dtype=np.int64)
            src, dst_b = key // nb, key % nb
            degree = np.bincount(src, minlength=nb).astype(np.int32)
            k = max(1, int(degree.max()) if degree.size else 1)
            table = np.repeat(np.arange(nb, dtype=np.int32)[:, None], k, axis=1)
            if key.size:
                starts = np.concatenate([[0], np.cumsum(degree)[:-1]])
                col = np.arange(key.shape[0]) - np.repeat(starts, degree)
                table[src, col] = dst_b
            edges = np.stack([src, dst_b], axis=1).astype(np.int32)
            for arr in (edges, table, degree):
                arr.setflags(write=False)
            self._edges = (edges, table, degree)
        return self._edges

    @property
    def edges(self) -> np.ndarray:
        """int32 [m, 2]: directed pairs (a, b) of adjacent block indices, sorted; both ways."""
        return self._adjacency()[0]

    @property
    def table(self) -> np.ndarray:
        """int32 [n_blocks, k]: each block's adjacent blocks (ascending), padded with itself.

        A successor table (action j of block a leads to ``table[a, j]``): the block MDP's
        "to block b" actions.
        """
        return self._adjacency()[1]

    @property
    def degree(self) -> np.ndarray:
        """int32 [n_blocks]: the number of adjacent blocks of each block."""
        return self._adjacency()[2]

    # ------------------------------------------------------------------ the world's API

    def _index(self, block: int) -> int:
        if self._pos is None:
            self._pos = {b: k for k, b in enumerate(self.blocks)}
        try:
            return self._pos[int(block)]
        except (KeyError, TypeError, ValueError):
            kind = "room" if self.level == 1 else "floor"
            raise UnknownPlaceError(f"no {kind} {block!r} in this world") from None

    def _edge(self, a: int, b: int) -> int | None:
        ia, ib = self._index(a), self._index(b)
        edges = self.edges
        lo, hi = np.searchsorted(edges[:, 0], [ia, ia + 1])
        e = int(lo + np.searchsorted(edges[lo:hi, 1], ib))
        if e < hi and int(edges[e, 1]) == ib:
            return e
        return None

    def neighbours(self, block: int) -> tuple[int, ...]:
        """Block numbers adjacent to ``block`` (by number), sorted."""
        ia = self._index(block)
        return tuple(self.blocks[int(b)] for b in self.table[ia, : int(self.degree[ia])])

    def adjacent(self, a: int, b: int) -> bool:
        """Whether block ``a`` is adjacent to block ``b`` (numbers)."""
        return self._edge(a, b) is not None

    def boundary(self, a: int, b: int) -> np.ndarray:
        """Free-cell indices of the cells of block ``a`` with a neighbour in block ``b``.

        Args:
            a: Block number of the source block.
            b: Block number of the neighbouring block.

        Returns:
            int32 array, sorted; empty if the blocks are not adjacent.
        """
        e = self._edge(a, b)
        if e is None:
            return np.empty(0, dtype=np.int32)
        indptr, cells = self._boundaries()
        return cells[indptr[e] : indptr[e + 1]]

    def pairs(self) -> list[tuple[int, int]]:
        """All adjacent (a, b) block-number pairs, both directions, sorted."""
        return [(self.blocks[int(a)], self.blocks[int(b)]) for a, b in self.edges]

    def _boundaries(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indptr [m+1], cells)``: the boundary cells of edge e, sorted, built once."""
        if self._boundary is None:
            boc = self.block_of_cell
            nb = self.n_blocks
            n = boc.shape[0]
            pairs, cells = [], []
            for lo, succ in self._chunks():
                here = boc[lo : lo + succ.shape[0]]
                for act in range(succ.shape[1]):
                    dst = boc[succ[:, act]]
                    cross = np.flatnonzero(dst != here)
                    pairs.append(here[cross].astype(np.int64) * nb + dst[cross])
                    cells.append(cross + lo)
            pair, cell = np.concatenate(pairs), np.concatenate(cells)
            if nb * nb * n < 2**62:
                key = np.unique(pair * n + cell)
                pair, cell = key // n, key % n
            else:
                order = np.lexsort((cell, pair))
                pair, cell = pair[order], cell[order]
                keep = np.ones(pair.shape[0], dtype=bool)
                keep[1:] = (pair[1:] != pair[:-1]) | (cell[1:] != cell[:-1])
                pair, cell = pair[keep], cell[keep]
            starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]]) if pair.size else pair
            indptr = np.append(starts, pair.shape[0]).astype(np.int64)
            boundary = cell.astype(np.int32)
            for arr in (indptr, boundary):
                arr.setflags(write=False)
            self._boundary = (indptr, boundary)
        return self._boundary

    def _chunks(self) -> Iterator[tuple[int, np.ndarray]]:
        """The successor table in chunks of :data:`MOVE_CHUNK` cells: ``(first cell, rows)``."""
        n = self.block_of_cell.shape[0]
        for lo in range(0, n, MOVE_CHUNK):
            yield lo, self._moves(lo, min(lo + MOVE_CHUNK, n))

    def __repr__(self) -> str:
        return f"BlockGraph(level={self.level}, blocks={self.n_blocks})"


def _index_dtype(n: int) -> type[np.signedinteger]:
    return np.int32 if n < 2**31 else np.int64


class Hierarchy:
    """The chain of partitions of a world's free cells, with a block graph per level.

    Level 0 blocks are the cells, level ``L >= 1`` blocks are those of ``graphs[L]``
    (rooms, floors); every block of a level lies inside one block of the next. A world
    builds its hierarchy once (``world.hierarchy``); everything here is built on first use
    and kept: nothing costs a pass over the cells per question asked, except
    :meth:`determines` on an explicit mask.

    Args:
        moves: ``moves(lo, hi)`` returns the successor table's rows of cells ``lo .. hi-1``
            (int32 [hi - lo, n_actions]); read in chunks when an adjacency is first needed
            (a level question needs only the partitions), so no world-sized table is needed.
        levels: per level >= 1, lowest first: ``(block numbers, block index of every
            cell, cells per block)``; each partition must refine the next one.

    Attributes:
        n_cells: number of free cells.
        top: the highest level.
        graphs: ``graphs[L]`` is the :class:`BlockGraph` of level ``L`` for ``L >= 1``
            (``graphs[0]`` is ``None``: level 0 is the cells themselves).
    """

    def __init__(
        self,
        moves: Callable[[int, int], np.ndarray],
        levels: list[tuple[tuple[int, ...], np.ndarray, np.ndarray]],
    ) -> None:
        if not levels:
            raise WorldError("a hierarchy needs at least one level of blocks")
        self.n_cells = int(levels[0][1].shape[0])
        graphs: list[BlockGraph | None] = [None]
        for i, (blocks, index, sizes) in enumerate(levels):
            parent = None
            if i + 1 < len(levels):
                parent = np.zeros(len(blocks), dtype=np.int64)
                parent[index] = levels[i + 1][1]
                parent.setflags(write=False)
            graphs.append(BlockGraph(i + 1, tuple(blocks), index, sizes, parent, moves, graphs[-1]))
        self.graphs = graphs
        self.top = len(levels)
        self._boc = {lv: g.block_of_cell for lv, g in enumerate(graphs) if g is not None}
        self._ancestors: dict[tuple[int, int], np.ndarray] = {}

    def graph(self, level: int) -> BlockGraph:
        """The :class:`BlockGraph` of a level ``1 .. top``."""
        if not (isinstance(level, int) and 1 <= level <= self.top):
            raise WorldError(f"level {level!r} has no block graph (levels 1..{self.top})")
        graph = self.graphs[level]
        assert graph is not None
        return graph

    def n_blocks(self, level: int) -> int:
        """Number of blocks at ``level`` (the number of cells at level 0)."""
        return self.n_cells if level == 0 else self.graph(level).n_blocks

    def block_of_cell(self, level: int) -> np.ndarray:
        """int32 [n_cells]: the block index at ``level`` (1 .. top) of every cell."""
        got = self._boc.get(level)
        return got if got is not None else self.graph(level).block_of_cell

    def ancestors(self, level: int, up: int) -> np.ndarray:
        """int64 [n_blocks(level)]: the block of level ``up`` (>= ``level``) holding each block."""
        key = (level, up)
        got = self._ancestors.get(key)
        if got is None:
            got = np.arange(self.n_blocks(level), dtype=np.int64)
            for lv in range(level, up):
                parent = self.graph(lv).parent
                assert parent is not None
                got = parent[got]
            got.setflags(write=False)
            self._ancestors[key] = got
        return got

    # ------------------------------------------------------------------ the level rule

    def determines(self, level: int, mask: np.ndarray) -> bool:
        """Whether the blocks of ``level`` determine ``mask`` (it is constant on each).

        Args:
            level: 0 .. top (level 0, the cells, determines every mask).
            mask: bool [n_cells].
        """
        if level == 0:
            return True
        graph = self.graph(level)
        m = np.asarray(mask, dtype=bool)
        return bool(np.array_equal(m, m[graph.representative][graph.block_of_cell]))

    def highest(self, determines: Callable[[int], bool]) -> int:
        """The highest level for which ``determines(level)`` holds (0 if none above 0).

        The one level rule: a set's level is the highest level whose blocks determine it,
        and a sub-problem's the highest level that determines all of its sets. Since the
        levels are nested it is found from the top down.
        """
        for level in range(self.top, 0, -1):
            if determines(level):
                return level
        return 0

    def level_of(self, mask: np.ndarray) -> int:
        """The highest level whose blocks determine ``mask`` (bool [n_cells])."""
        return self.highest(lambda level: self.determines(level, mask))

    def __repr__(self) -> str:
        sizes = ", ".join(str(self.n_blocks(lv)) for lv in range(self.top + 1))
        return f"Hierarchy(blocks per level: {sizes})"
