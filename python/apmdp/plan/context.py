"""The planner's per-world context: the models AP-MDP builds from a world, with bounded memory.

The world owns its hierarchy (``world.hierarchy``: partitions, block graphs, the level
rule). What only the planner needs lives here, built on first use and shared by every
planning call on the world:

- the level-0 MDP handle (the world's own ``world.to_mdp(0.0)``, fetched once),
- the MDP of every level's block graph ("to block b" actions),
- rooms as small local models (:class:`LocalRoom`), kept in an LRU bounded by their
  local states summed,
- the blocks' letters of each cell labelling (:class:`~apmdp.plan.guards.LetterBlocks`)
  and its guards, kept in an LRU bounded by the number of labellings (and by the bytes of
  the labelling arrays kept, which only small worlds keep: a labelling is read through
  :class:`~apmdp.plan.letters.CellLetters`),
- the block masks of "reach block b2, stay in block b" one level down,
- a few sets of blocks (a floor) as local level-0 models (:class:`LocalRegion`), for the
  level-0 sub-problems that stay in them (kept up to :data:`REGION_STATES` states; a
  larger one is not kept),
- per slip probability, every room's options toward its neighbours with their models,
  and every floor's (:class:`~apmdp.plan.slippery.WorldOptions`), kept in an LRU bounded
  by their bytes (:data:`OPTION_BYTES`; the latest two are kept whatever their size).

Nothing here is proportional to the world per cached room: a room's local model indexes
only its own cells and rim. A context is found with :func:`context_of`; contexts of at
most :data:`MAX_WORLDS` worlds are kept, each dropped with its world.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import NamedTuple

import numpy as np

from apmdp.env.hierarchy import Hierarchy
from apmdp.env.labels import LetterLayout
from apmdp.env.world import World
from apmdp.mdp import MDP
from apmdp.plan.guards import (
    LRU,
    MAX_BIT_LETTERS,
    Guard,
    LetterBlocks,
    LetterGuard,
    MaskGuard,
    letter_blocks,
    letter_blocks_of_layout,
)
from apmdp.plan.letters import CellLetters, layout_of
from apmdp.plan.slippery import WorldOptions, build_world_options
from apmdp.plan.solver import Hop

__all__ = [
    "DEFAULT_LABELLINGS",
    "DEFAULT_LOCAL_STATES",
    "MAX_WORLDS",
    "EdgeCache",
    "LocalRegion",
    "LocalRoom",
    "PlanningContext",
    "context_of",
]

#: Default bound of the room cache: local states (room cells and rims) summed over rooms.
DEFAULT_LOCAL_STATES = 1 << 19
#: Default bound of the letter-blocks cache: labellings (one per set of propositions).
DEFAULT_LABELLINGS = 64
#: ... and the most bytes of labelling arrays its entries may keep alive together (at least
#: two entries are kept). Only worlds of at most :data:`~apmdp.plan.letters.KEPT_CELLS`
#: cells keep them (4 MB each at most); larger worlds' labellings hold no array.
LABELLING_BYTES = 1 << 28
#: Worlds whose planning context is kept (least recently planned on dropped first).
MAX_WORLDS = 8
#: Guards kept per labelling (least recently used dropped first).
MAX_GUARDS = 1024
#: Transition tables whose edges are kept per labelling (likewise), and the most bytes of
#: their keys (the tables themselves) kept together.
MAX_TABLES = 256
TABLE_BYTES = 1 << 22
#: Block masks kept for "reach block b2, stay in block b" one level down: entries, bytes.
MAX_CHILDREN = 4096
CHILDREN_BYTES = 1 << 26
#: Local states kept in the cache of block sets' local models (a larger model on its own
#: is not kept: the planning call that asked for it keeps it while it runs).
REGION_STATES = 1 << 23
#: Bytes of option models kept (rooms' and floors' options, over every slip probability
#: asked about).
OPTION_BYTES = 1 << 28
#: Cells per chunk when a block set's local model is built (bounds its temporaries).
REGION_CHUNK = 1 << 20
#: Runs of consecutive cells at least this long (on average) are read run by run.
RUN_CELLS = 1 << 12


def _successor_rows(world: World, cells: np.ndarray) -> np.ndarray:
    """``world.successors(cells)`` (sorted cells), read run by run when the runs are long.

    A floor's cells are one run of consecutive indices: its rows come from the world's
    grid of the few layers around them (``World._successor_rows``, as the block graphs
    read them), about ten times faster than one search per cell and move.
    """
    m = cells.shape[0]
    starts = np.flatnonzero(np.diff(cells) != 1) + 1
    if m == 0 or m < RUN_CELLS * (starts.shape[0] + 1):
        return world.successors(cells)
    out = np.empty((m, 6), dtype=np.int32)
    bounds = np.concatenate([[0], starts, [m]]).tolist()
    for i, j in pairwise(bounds):
        first = int(cells[i])
        for lo in range(i, j, REGION_CHUNK):
            hi = min(lo + REGION_CHUNK, j)
            out[lo:hi] = world._successor_rows(first + lo - i, first + hi - i)
    return out


@dataclass(frozen=True)
class LocalRoom:
    """A room as a small level-0 model (see :meth:`PlanningContext.local_room`).

    Attributes:
        room: the room (block index at level 1).
        cells: int64[k], the world cell of every local state: the room's cells first
            (ascending), then the cells outside it one move away (ascending).
        n_inside: the number of the room's own cells.
        inside: int64[n_inside], the room's own cells (``cells[:n_inside]``).
        cell_list: ``cells`` as a list of ints (plans are mapped back through it).
        rooms: int32[k], the room of every local state.
        table: int32[k, n_actions], the local successor table.
        mdp: the table as an :class:`apmdp.MDP`.
    """

    room: int
    cells: np.ndarray
    n_inside: int
    inside: np.ndarray
    cell_list: list[int]
    rooms: np.ndarray
    table: np.ndarray
    mdp: MDP
    _hops: dict[int, tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, repr=False, compare=False
    )
    _models: dict[int, Hop] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_states(self) -> int:
        """Number of local states."""
        return int(self.cells.shape[0])

    def local_of(self, cell: int) -> int:
        """The local state of a world cell of the room or its rim.

        Raises:
            KeyError: the cell is neither in the room nor one move outside it.
        """
        m = self.n_inside
        i = int(self.inside.searchsorted(cell))
        if i < m and self.inside[i] == cell:
            return i
        rim = self.cells[m:]
        j = int(np.searchsorted(rim, cell))
        if j < rim.shape[0] and int(rim[j]) == cell:
            return m + j
        raise KeyError(f"cell {cell} is not in room {self.room} or its rim")

    def hop_masks(self, room2: int) -> tuple[np.ndarray, np.ndarray]:
        """``(goal, avoid)`` over the local states for "reach ``room2``, stay in the room"."""
        got = self._hops.get(room2)
        if got is None:
            goal = self.rooms == room2
            avoid = ~(goal | (self.rooms == self.room))
            goal.setflags(write=False)
            avoid.setflags(write=False)
            got = self._hops[room2] = (goal, avoid)
        return got

    def hop(self, room2: int) -> Hop:
        """The hop "reach ``room2``, stay in the room" on this model (cached)."""
        got = self._models.get(room2)
        if got is None:
            goal, avoid = self.hop_masks(room2)
            got = self._models[room2] = Hop(self.mdp, goal, avoid, self.cells)
        return got


class LocalRegion(NamedTuple):
    """Some blocks of one level as a small level-0 model (see :meth:`PlanningContext.local_region`).

    Attributes:
        cells: int64[k] (sorted, read-only), the world cell of every local state: the
            blocks' cells and the cells outside them one move away, in world order.
        table: int32[k, n_actions] (read-only), the local successor table (a cell outside
            the blocks moves to itself).
        mdp: the table as an :class:`apmdp.MDP`.
    """

    cells: np.ndarray
    table: np.ndarray
    mdp: MDP


class Labelling:
    """What the context keeps per cell labelling: its blocks' letters and its guards.

    Attributes:
        ref: an explicit labelling array (weakly: the entry is valid while it is alive),
            or ``None`` for the world's labelling over a set of propositions.
        cells: the labelling's letters per cell (what its guards read).
        lb: the blocks' letters.
        weights: int64 [n_letters], ``2**letter`` (a letter mask's bit set is one dot).
        guards: the guards over this labelling by bit set (LRU, :data:`MAX_GUARDS`).
        tables: the edge caches of the transition tables over it (LRU, :data:`MAX_TABLES`
            tables, :data:`TABLE_BYTES` bytes of tables).
    """

    __slots__ = ("cells", "guards", "lb", "ref", "tables", "weights")

    def __init__(
        self,
        ref: weakref.ref[np.ndarray] | None,
        cells: CellLetters,
        lb: LetterBlocks,
        lock: threading.Lock,
    ) -> None:
        self.ref = ref
        self.cells = cells
        self.lb = lb
        self.weights = np.left_shift(np.int64(1), np.arange(lb.n_letters, dtype=np.int64))
        self.guards: LRU[int, LetterGuard] = LRU(MAX_GUARDS, lock=lock)
        self.tables: LRU[tuple[tuple[int, ...], bytes], EdgeCache]
        self.tables = LRU(MAX_TABLES, TABLE_BYTES, lock=lock)


class EdgeCache:
    """An automaton's edges over one labelling, as AP-MDP sees them (shared by calls).

    Attributes:
        sets: ``(q, q2) -> (goal, stay)`` guards of each edge asked about.
        levels: per ``(level rule, landmarks)``, ``(q, q2) -> level`` of each edge (only
            rules that are functions of the guards are kept here).
    """

    __slots__ = ("levels", "sets")

    def __init__(self) -> None:
        self.sets: dict[tuple[int, int], tuple[Guard, Guard]] = {}
        self.levels: dict[tuple[str, bool], dict[tuple[int, int], int]] = {}


class PlanningContext:
    """What AP-MDP builds from one world, kept for every planning call on it.

    Shared by threads planning on the world: its caches are :class:`~apmdp.plan.guards.LRU`
    caches under one lock per context (taken to insert and evict, not to read a kept entry);
    two threads missing the same entry may both build it, and both get the one kept.
    A context is not picklable: it belongs to its world in one process (a worker process
    builds its own world, and its context, from the world's payload).

    Args:
        world: the world.
        max_local_states: bound of the room cache (local states summed over rooms).
        max_labellings: bound of the letter-blocks cache (labellings).

    Attributes:
        hierarchy: the world's hierarchy.
        n_cells: number of free cells.
        max_local_states: the room cache's bound.
        max_labellings: the letter-blocks cache's bound.
        build_seconds: seconds the calling thread spent building the models here (block
            and room MDPs).
    """

    def __init__(
        self,
        world: World,
        *,
        max_local_states: int = DEFAULT_LOCAL_STATES,
        max_labellings: int = DEFAULT_LABELLINGS,
    ) -> None:
        self.hierarchy: Hierarchy = world.hierarchy
        self.n_cells = int(world.n_cells)
        self.max_local_states = int(max_local_states)
        self.max_labellings = int(max_labellings)
        self._world = weakref.ref(world)
        self._lock = lock = threading.Lock()
        self._cell_mdp: MDP | None = None
        self._block_mdps: dict[int, MDP] = {}
        self._local: LRU[int, LocalRoom] = LRU(None, self.max_local_states, keep=1, lock=lock)
        self._children: LRU[tuple[int, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]
        self._children = LRU(MAX_CHILDREN, CHILDREN_BYTES, lock=lock)
        # Bounded by count and by the bytes of the labelling arrays kept (two at least).
        self._letters: LRU[Hashable, Labelling] = LRU(
            self.max_labellings, LABELLING_BYTES, keep=2, lock=lock
        )
        self._regions: LRU[tuple[int, bytes], LocalRegion] = LRU(
            None, REGION_STATES, keep=0, lock=lock
        )
        self._options: LRU[tuple[float, int], WorldOptions] = LRU(
            None, OPTION_BYTES, keep=2, lock=lock
        )
        # Per thread: a planning call reads the builds of its own thread only, also when
        # other threads plan on the same world (and build into the shared caches) meanwhile.
        self._built = threading.local()

    @property
    def build_seconds(self) -> float:
        """Seconds this thread has spent building the models here (block and room MDPs)."""
        return float(getattr(self._built, "seconds", 0.0))

    def _add_build(self, seconds: float) -> None:
        self._built.seconds = self.build_seconds + seconds

    def __reduce__(self) -> str | tuple[object, ...]:
        raise TypeError(
            "a PlanningContext belongs to its world in one process and is not pickled: "
            "ship the world (its spec or world-file data) and call context_of(world) there"
        )

    # ------------------------------------------------------------------ shared models

    def _alive(self) -> World:
        world = self._world()
        if world is None:
            raise RuntimeError("the world of this planning context is gone")
        return world

    def cell_mdp(self) -> MDP:
        """The level-0 MDP: the world's own deterministic one (fetched once)."""
        if self._cell_mdp is None:
            self._cell_mdp = self._alive().to_mdp(0.0)
        return self._cell_mdp

    @property
    def succ(self) -> np.ndarray:
        """The world's successor table (a level-0 solve over the whole world needs it)."""
        return self._alive().successor_table()

    def block_mdp(self, level: int) -> MDP:
        """The MDP of the level's block graph ("to block b" actions; built once)."""
        mdp = self._block_mdps.get(level)
        if mdp is None:
            t0 = time.perf_counter()
            table = np.ascontiguousarray(self.hierarchy.graph(level).table, dtype=np.int32)
            mdp = self._block_mdps[level] = MDP.from_successors(table)
            self._add_build(time.perf_counter() - t0)
        return mdp

    def local_room(self, room: int) -> LocalRoom:
        """The level-0 successor table of one room and its outside neighbours (cached).

        Local states ``0 .. m-1`` are the room's cells, ``m ..`` the cells outside it one
        move away (each its own state, moving to itself): a sub-problem that stays in the
        room is solved on this small table instead of the whole world, with the same
        reachable states and the same counts. The cache keeps the most recently used
        rooms up to ``max_local_states`` local states in all.
        """
        local = self._local.get(room)
        if local is not None:
            return local
        t0 = time.perf_counter()
        world = self._alive()
        inside = np.asarray(world.room_cells(room), dtype=np.int64)
        succ = world.successors(inside)
        flat = succ.reshape(-1)
        m = inside.shape[0]
        pos = np.searchsorted(inside, flat)
        hit = inside[np.minimum(pos, m - 1)] == flat
        outside = np.unique(flat[~hit]).astype(np.int64)
        index = np.where(hit, pos, m + np.searchsorted(outside, flat))
        k = m + outside.shape[0]
        table = np.concatenate(
            [
                index.reshape(succ.shape),
                np.repeat(np.arange(m, k, dtype=np.int64)[:, None], succ.shape[1], axis=1),
            ]
        )
        table = np.ascontiguousarray(table, dtype=np.int32)
        cells = np.concatenate([inside, outside])
        rooms = np.ascontiguousarray(self.hierarchy.block_of_cell(1)[cells], dtype=np.int32)
        for a in (cells, rooms, table):
            a.setflags(write=False)
        local = LocalRoom(
            room, cells, m, cells[:m], cells.tolist(), rooms, table, MDP.from_successors(table)
        )
        local = self._local.put(room, local, k)
        self._add_build(time.perf_counter() - t0)
        return local

    def local_region(self, level: int, blocks: np.ndarray) -> LocalRegion:
        """The level-0 model of some blocks of ``level`` and the cells one move outside.

        As :meth:`local_room` for a set of blocks (e.g. one floor), but with the local
        states in world order (the blocks' cells and the outside cells interleaved as
        their indices are): a sub-problem whose stay cells lie in the blocks is solved on
        it with the same reachable states, in the same order, as on the whole world.
        Kept in an LRU of at most :data:`REGION_STATES` local states (a model larger on its
        own is not kept: the planning call keeps it while it runs, see
        :meth:`apmdp.plan.levels.LevelSolver.level0`).

        Args:
            level: the blocks' level (>= 1).
            blocks: bool [n_blocks(level)], the blocks.
        """
        key = (level, np.packbits(blocks).tobytes())
        got = self._regions.get(key)
        if got is not None:
            return got
        t0 = time.perf_counter()
        world = self._alive()
        h = self.hierarchy
        rooms = np.flatnonzero(blocks[h.ancestors(1, level)] if level > 1 else blocks)
        inside = np.sort(np.concatenate([world.room_cells(int(r)) for r in rooms]))
        succ = _successor_rows(world, inside)
        boc = h.block_of_cell(level)
        chunks = range(0, inside.shape[0], REGION_CHUNK)  # int64 temporaries per chunk only
        rim_parts = [np.zeros(0, dtype=np.int64)]
        for lo in chunks:
            flat = succ[lo : lo + REGION_CHUNK].reshape(-1)
            rim_parts.append(np.unique(flat[~blocks[boc[flat]]]).astype(np.int64))
        rim = np.unique(np.concatenate(rim_parts))
        cells = np.sort(np.concatenate([inside.astype(np.int64), rim]))
        table = np.empty((cells.shape[0], succ.shape[1]), dtype=np.int32)
        for lo in chunks:
            rows = succ[lo : lo + REGION_CHUNK]
            local = np.searchsorted(cells, rows.reshape(-1)).reshape(rows.shape)
            table[np.searchsorted(cells, inside[lo : lo + REGION_CHUNK])] = local
        del succ
        at_rim = np.searchsorted(cells, rim)
        table[at_rim] = at_rim[:, None]
        for a in (cells, table):
            a.setflags(write=False)
        got = LocalRegion(cells, table, MDP.from_successors(table))
        got = self._regions.put(key, got, int(cells.shape[0]))
        self._add_build(time.perf_counter() - t0)
        return got

    def world_options(self, slip: float, level: int = 1) -> tuple[WorldOptions, int]:
        """Every block's options toward its neighbours on the world moving with ``slip``.

        The rooms' options (``level`` 1) or the floors' (``level`` 2). Built on first use
        (:func:`~apmdp.plan.slippery.build_world_options`) and kept (an LRU over slip
        probabilities and levels, by bytes: :data:`OPTION_BYTES`, the latest two kept
        whatever their size: the rooms' and the floors' of one slip).

        Returns:
            The options, and the number of options this call built (0 when kept).
        """
        key = (float(slip), int(level))
        got = self._options.get(key)
        if got is not None:
            return got, 0
        t0 = time.perf_counter()
        built = build_world_options(self._alive(), slip, level)
        got = self._options.put(key, built, built.nbytes)
        self._add_build(time.perf_counter() - t0)
        return got, built.n_options

    def closure(self, level: int, seeds: np.ndarray, through: np.ndarray) -> np.ndarray:
        """The blocks of ``level`` reached from ``seeds`` through blocks of ``through``.

        ``seeds`` (bool per block) and every block of ``through`` connected to them in
        the block graph by blocks of ``through``: one search in the core over the block
        graph's MDP (its edges go both ways, so the blocks that reach a seed through
        ``through`` blocks are those reached from one).
        """
        return self.block_mdp(level).backward_reachable(seeds, through)

    def reached_rooms(self, start: int, stay: Guard) -> np.ndarray:
        """Rooms holding every cell a level-0 solve from ``start`` moves on from.

        The start's room and the rooms connected to it through rooms with a stay cell:
        a stay cell reached from ``start`` through stay cells lies in one of them (from
        the guards' blocks and the room graph, no pass over the cells).
        """
        seeds = np.zeros(self.hierarchy.n_blocks(1), dtype=bool)
        seeds[int(self.hierarchy.block_of_cell(1)[start])] = True
        return self.closure(1, seeds, stay.any_blocks(1))

    @property
    def cached_rooms(self) -> int:
        """Number of rooms in the local-model cache."""
        return len(self._local)

    @property
    def cached_local_states(self) -> int:
        """Local states summed over the rooms in the cache."""
        return self._local.size

    def children_masks(
        self, level: int, block2: int, block: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Masks over the blocks of ``level - 1``: inside ``block2``, inside ``block``, neither.

        Read-only and cached: the block-level goal, stay and avoid of "reach ``block2``,
        stay in ``block``" one level down.
        """
        key = (level, block2, block)
        got = self._children.get(key)
        if got is None:
            parent = self.hierarchy.graph(level - 1).parent
            assert parent is not None
            goal, stay = parent == block2, parent == block
            avoid = ~(goal | stay)
            for a in (goal, stay, avoid):
                a.setflags(write=False)
            got = self._children.put(key, (goal, stay, avoid), 3 * goal.nbytes)
        return got

    def cell_letters(self, props: tuple[str, ...]) -> CellLetters:
        """The world's labelling by the letters over ``props`` (sorted, distinct).

        The one kept with the labelling's entry when there is one: on large worlds it
        reads a few cells' letters from the world's letter layout and keeps no array.
        """
        hit = self._letters.get(("props", props))
        if hit is not None:
            return hit.cells
        return CellLetters.of_world(self._alive(), props)

    def _labelling(
        self,
        labelling: np.ndarray | CellLetters,
        n_letters: int,
        layout: Callable[[], LetterLayout | None] | None = None,
    ) -> Labelling | None:
        """The cache entry of one cell labelling (LRU; ``None`` past the bit-set size).

        ``labelling`` is an explicit array (kept weakly) or a :class:`CellLetters` (from
        :meth:`cell_letters`). The blocks' letters are read from the labelling's letter
        layout (``layout``, when given, returns it; a world's labelling over a set of
        propositions has its own), without a pass over the cells.
        """
        if n_letters > MAX_BIT_LETTERS:
            return None
        key: Hashable = (
            ("array", id(labelling)) if isinstance(labelling, np.ndarray) else labelling.key
        )
        hit = self._letters.get(key)
        if hit is not None and (hit.ref is None or hit.ref() is labelling):
            return hit
        ref: weakref.ref[np.ndarray] | None = None
        if isinstance(labelling, np.ndarray):
            ref, cells = weakref.ref(labelling), CellLetters.of_array(labelling)
        else:
            cells = labelling
        if layout is not None:
            lay = layout()
        elif cells.props is not None:
            lay = layout_of(self._alive(), cells.props)
        else:
            lay = None
        if lay is not None and len(lay.letters) == n_letters:
            lb = letter_blocks_of_layout(self.hierarchy, lay)
        else:
            lb = letter_blocks(self.hierarchy, cells.full(), n_letters)
        letters = self._letters
        kept = cells.kept_bytes
        # A dropped entry is freed at once: no guard refers to another (no cycles).
        return letters.put(
            key, Labelling(ref, cells, lb, self._lock), kept, replace=hit is not None
        )

    def letter_blocks(
        self, labelling: np.ndarray | CellLetters, n_letters: int
    ) -> LetterBlocks | None:
        """The letters of every block for one cell labelling (LRU per labelling).

        ``labelling``: an explicit array (held weakly) or :meth:`cell_letters`. ``None``
        for alphabets over :data:`~apmdp.plan.guards.MAX_BIT_LETTERS` letters.
        """
        entry = self._labelling(labelling, n_letters)
        return None if entry is None else entry.lb

    def guard(
        self,
        letters: np.ndarray,
        labelling: np.ndarray | CellLetters,
        layout: Callable[[], LetterLayout | None] | None = None,
    ) -> Guard:
        """The cells whose letter is in ``letters`` (bool per letter), answered per block.

        A :class:`~apmdp.plan.guards.LetterGuard` over the labelling's blocks' letters,
        kept with the labelling: what it derives (the levels that determine it, its
        blocks) is a function of the letters and the world only, so every planning call
        over the labelling shares it. A :class:`~apmdp.plan.guards.MaskGuard` for
        alphabets too large for bit sets. ``labelling`` and ``layout``: as for the
        blocks' letters (see :meth:`letter_blocks` and :meth:`_labelling`).
        """
        entry = self._labelling(labelling, int(letters.shape[0]), layout)
        if entry is None:
            full = labelling if isinstance(labelling, np.ndarray) else labelling.full()
            return MaskGuard(self.hierarchy, letters[full])
        bits = int(letters @ entry.weights)
        got = entry.guards.get(bits)
        if got is None:
            got = LetterGuard(
                self.hierarchy, letters, entry.cells, entry.lb, bits=bits, lock=self._lock
            )
            got = entry.guards.put(bits, got)
        return got

    def edges(
        self,
        labelling: np.ndarray | CellLetters,
        delta: np.ndarray,
        layout: Callable[[], LetterLayout | None] | None = None,
    ) -> EdgeCache:
        """The edge cache of a transition table over a labelling (shared by calls on it).

        Kept with the labelling, at most :data:`MAX_TABLES` tables each; a fresh one for
        alphabets too large for bit sets.
        """
        entry = self._labelling(labelling, int(delta.shape[1]), layout)
        if entry is None:
            return EdgeCache()
        key = (delta.shape, np.ascontiguousarray(delta).tobytes())
        got = entry.tables.get(key)
        if got is None:
            got = entry.tables.put(key, EdgeCache(), len(key[1]))
        return got

    @property
    def cached_labellings(self) -> int:
        """Number of labellings in the letter-blocks cache."""
        return len(self._letters)


#: Planning contexts by world identity (a world's ``__eq__`` compares its arrays: too slow
#: for a lookup on every planning call), least recently used first.
_contexts: OrderedDict[int, tuple[weakref.ref[World], PlanningContext]] = OrderedDict()
#: Held to insert into (and evict from) :data:`_contexts`; a lookup takes it not.
_CONTEXTS_LOCK = threading.Lock()
#: Keys of dead worlds whose entries :func:`context_of` drops (a world's weakref callback
#: runs wherever the world dies, maybe while the lock is held: it then leaves them here).
_dead: list[tuple[int, weakref.ref[World]]] = []


def context_of(world: World) -> PlanningContext:
    """The planning context of ``world`` (made on first use; dropped with the world).

    Args:
        world: the world.

    Returns:
        The world's :class:`PlanningContext`.
    """
    key = id(world)
    hit = _contexts.get(key)
    if hit is not None and hit[0]() is world:
        try:  # noqa: SIM105 (a hot path: cheaper than contextlib.suppress)
            _contexts.move_to_end(key)
        except KeyError:  # evicted by another thread meanwhile
            pass
        return hit[1]

    def forget(ref: weakref.ref[World], k: int = key) -> None:
        if _CONTEXTS_LOCK.acquire(blocking=False):
            try:
                _forget(k, ref)
            finally:
                _CONTEXTS_LOCK.release()
        else:
            _dead.append((k, ref))

    ctx = PlanningContext(world)
    with _CONTEXTS_LOCK:
        while _dead:
            _forget(*_dead.pop())
        hit = _contexts.get(key)
        if hit is not None and hit[0]() is world:  # another thread made it first
            return hit[1]
        _contexts[key] = (weakref.ref(world, forget), ctx)
        _contexts.move_to_end(key)
        while len(_contexts) > MAX_WORLDS:
            _contexts.popitem(last=False)
    return ctx


def _forget(key: int, ref: weakref.ref[World]) -> None:
    """Drop the context of a dead world (``_CONTEXTS_LOCK`` held)."""
    got = _contexts.get(key)
    if got is not None and got[0] is ref:
        del _contexts[key]
