"""A simulated drone: moves one cell per action and sometimes slips.

The slip model is the world's (:mod:`apmdp.env.actions`): with probability ``slip`` the
intended move is replaced by one of its alternatives, chosen uniformly (north and south
slip to west or east, west and east to north or south, up and down to one of the four
horizontal moves). A move into a wall or out of the arena leaves the drone where it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from apmdp.env.actions import ACTIONS, SLIP_ALTERNATIVES, action_id
from apmdp.errors import InvalidArgumentError

if TYPE_CHECKING:
    from apmdp.env.world import World

__all__ = ["Move", "SimulatedDrone", "as_generator"]

Cell = tuple[int, int, int]


def as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A numpy random generator from a seed, a generator (used as is) or None (fresh entropy).

    Raises:
        InvalidArgumentError: If the seed is of another type or negative.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise InvalidArgumentError(
            f"seed is {seed!r}; expected a non-negative int, a numpy Generator or None"
        )
    return np.random.default_rng(int(seed))


@dataclass(frozen=True)
class Move:
    """One executed action.

    Attributes:
        before: The cell before the move.
        intended: The commanded action.
        actual: The action that happened (differs from ``intended`` on a slip).
        after: The cell after the move.
    """

    before: Cell
    intended: str
    actual: str
    after: Cell

    @property
    def slipped(self) -> bool:
        """Whether the drone did something other than it was told."""
        return self.actual != self.intended


class SimulatedDrone:
    """A drone in a world, executing one action at a time.

    Args:
        world: The world (the arena).
        slip: Slip probability in [0, 1).
        seed: Seed of the slips (``int``, ``numpy.random.Generator`` or ``None``).
        start: The start cell (default: the world's).

    Raises:
        InvalidArgumentError: On a bad slip or seed.
        CellError: If the start is not a free cell.
    """

    def __init__(
        self,
        world: World,
        *,
        slip: float = 0.0,
        seed: int | np.random.Generator | None = None,
        start: Sequence[int] | None = None,
    ) -> None:
        if isinstance(slip, bool) or not isinstance(slip, int | float) or not 0 <= slip < 1:
            raise InvalidArgumentError(f"slip is {slip!r}; expected a probability in [0, 1)")
        self.world = world
        self.slip = float(slip)
        self.rng = as_generator(seed)
        cell = tuple(int(v) for v in (world.start if start is None else start))
        world.index_of(cell)  # raises CellError on a wall or out of bounds
        self._cell: Cell = (cell[0], cell[1], cell[2])

    @property
    def cell(self) -> Cell:
        """Where the drone is."""
        return self._cell

    def move(self, action: str | int) -> Move:
        """Execute one action (possibly slipping) and return what happened.

        Raises:
            WorldError: If the action is not one of the six.
        """
        a = action_id(action)
        actual = a
        if self.slip > 0 and self.rng.random() < self.slip:
            alts = SLIP_ALTERNATIVES[a]
            actual = alts[int(self.rng.integers(len(alts)))]
        before = self._cell
        after = self.world.step(before, actual)
        self._cell = (int(after[0]), int(after[1]), int(after[2]))
        return Move(before, ACTIONS[a], ACTIONS[actual], self._cell)
