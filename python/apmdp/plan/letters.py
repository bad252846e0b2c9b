"""The letter of each cell for one labelling, without keeping a world-sized array.

A task's labelling is the world's cells labelled by the letters over the task's
propositions (``world.letters(props)``: an int32 array over every cell, 400 MB at 10^8
cells). AP-MDP reads it at a few cells only (a start cell, a hand-off, a room's cells):
:class:`CellLetters` answers those from the world's letter layout (``world.letter_layout``:
a letter per room and the few cells named individually), and fetches the whole array
only when a level-0 solve over the whole world asks for it, from the world's own
bounded cache, without keeping it. On small worlds (at most :data:`KEPT_CELLS` cells) the
array is kept: a gather from it is faster than a search of the layout.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from apmdp.env.labels import LetterLayout
    from apmdp.env.world import World

__all__ = ["KEPT_CELLS", "MAX_LAYOUT_PROPS", "CellLetters", "layout_of"]

#: Largest world whose labellings are kept as whole arrays (4 MB each).
KEPT_CELLS = 1 << 20
#: Most propositions ``World.letter_layout`` takes (one 64-bit code per room).
MAX_LAYOUT_PROPS = 64


def layout_of(world: World, props: tuple[str, ...]) -> LetterLayout | None:
    """The world's letter layout over ``props``; ``None`` past :data:`MAX_LAYOUT_PROPS`."""
    return world.letter_layout(props) if len(props) <= MAX_LAYOUT_PROPS else None


class CellLetters:
    """The letters of the cells under one labelling: a few at a time, or all of them.

    Build one with :meth:`of_world` (a world and a set of propositions: what the planner
    uses) or :meth:`of_array` (an explicit labelling array, held weakly).

    Attributes:
        key: identifies the labelling within its world (a cache key).
        props: the propositions of a world's labelling (``None`` for an array).
    """

    __slots__ = ("_array", "_fetch", "_layout", "_rooms", "key", "props")

    def __init__(
        self,
        key: Hashable,
        fetch: Callable[[], np.ndarray],
        *,
        props: tuple[str, ...] | None = None,
        array: np.ndarray | None = None,
        layout: LetterLayout | None = None,
        rooms: np.ndarray | None = None,
    ) -> None:
        self.key = key
        self.props = props
        self._fetch = fetch
        self._array = array
        self._layout = layout
        self._rooms = rooms

    @classmethod
    def of_world(cls, world: World, props: tuple[str, ...]) -> CellLetters:
        """The labelling of ``world`` by the letters over ``props`` (sorted, distinct).

        The world is held weakly. Its array is kept only on worlds of at most
        :data:`KEPT_CELLS` cells; on larger ones a few cells' letters come from the
        layout, and the array is fetched (from the world's cache) each time it is asked.

        Raises:
            UnknownPropositionError: a proposition the world lacks.
        """
        ref = weakref.ref(world)

        def fetch() -> np.ndarray:
            w = ref()
            if w is None:
                raise RuntimeError("the world of this labelling is gone")
            return np.ascontiguousarray(w.letters(props)[1], dtype=np.int32)

        key = ("props", props)
        if world.n_cells <= KEPT_CELLS:
            return cls(key, fetch, props=props, array=fetch())
        layout = layout_of(world, props)
        if layout is None:
            return cls(key, fetch, props=props)
        return cls(key, fetch, props=props, layout=layout, rooms=world.room_index)

    @classmethod
    def of_array(cls, letter_of_cell: np.ndarray) -> CellLetters:
        """An explicit labelling array (held weakly: valid while the caller keeps it)."""
        ref = weakref.ref(letter_of_cell)

        def fetch() -> np.ndarray:
            got = ref()
            if got is None:
                raise RuntimeError("the labelling array of this guard is gone")
            return got

        return cls(("array", id(letter_of_cell)), fetch)

    @property
    def kept_bytes(self) -> int:
        """Bytes of the labelling array this object keeps alive (0 on large worlds)."""
        return 0 if self._array is None else int(self._array.nbytes)

    def full(self) -> np.ndarray:
        """int32 [n_cells]: the letter of every cell (world-sized: level-0 solves only)."""
        return self._array if self._array is not None else self._fetch()

    def at(self, cells: np.ndarray) -> np.ndarray:
        """The letters of ``cells`` (free-cell indices), shaped like them."""
        if self._array is not None:
            return self._array[cells]
        if self._layout is not None:
            assert self._rooms is not None
            return self._layout.letter_of(np.asarray(cells), self._rooms)
        return self._fetch()[cells]

    def of(self, cell: int) -> int:
        """The letter of one cell."""
        if self._array is not None:
            return int(self._array[cell])
        return int(self.at(np.array([cell], dtype=np.int64))[0])
