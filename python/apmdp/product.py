"""The reachable product of a world MDP with a deterministic automaton (built in Rust).

Convention (DESIGN.md, as the paper): a move to world state ``s'`` takes the automaton from
``q`` to ``q' = delta[q, letter_of_state[s']]``, and the product starts at
``(start, delta[q0, letter_of_state[start]])``. Only product states reachable from there are
built, breadth first (product state 0 is the start); accepting and rejecting product states
are terminal (self-loops, never expanded).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from apmdp import _core
from apmdp._arrays import as_index, as_mask
from apmdp.errors import InvalidArgumentError, InvalidModelError
from apmdp.mdp import MDP
from apmdp.solve import _integer, _show

__all__ = ["DEFAULT_MAX_PRODUCT_STATES", "Product", "build_product"]

#: Default cap on the number of product states (an error beyond it, never a hang).
DEFAULT_MAX_PRODUCT_STATES: int = _core.DEFAULT_MAX_PRODUCT_STATES
#: Product states are 32-bit ids: a larger ``max_states`` is the same as this.
_MAX_IDS = 2**32 - 2


@dataclass(frozen=True)
class Product:
    """A product MDP and the map from its states to (world state, automaton state).

    Attributes:
        mdp: The product MDP (deterministic when the world is; actions are the world's).
        state: World state of each product state (``uint32``, the core's ids, not copied).
        q: Automaton state of each product state (``uint32``).
        accepting: Product states whose automaton state is accepting (use as ``target``).
        rejecting: Product states whose automaton state is rejecting (use as ``avoid``).
        start: The start product state (always 0).
    """

    mdp: MDP
    state: NDArray[np.uint32]
    q: NDArray[np.uint32]
    accepting: NDArray[np.bool_]
    rejecting: NDArray[np.bool_]
    start: int = 0

    @property
    def n_states(self) -> int:
        """Number of product states."""
        return self.mdp.n_states


def build_product(
    world: MDP,
    letter_of_state: ArrayLike,
    delta: ArrayLike,
    *,
    q0: int,
    accepting: ArrayLike,
    rejecting: ArrayLike | None = None,
    start: int,
    max_states: int = DEFAULT_MAX_PRODUCT_STATES,
) -> Product:
    """Builds the reachable product of ``world`` with a deterministic automaton.

    Args:
        world: The level-0 world MDP (a successor table, or CSR for slip).
        letter_of_state: ``int[n_states]``, the letter id of every world state.
        delta: ``int[n_q, n_letters]``, the automaton's transition table over letter ids.
        q0: The automaton's initial state.
        accepting: ``bool[n_q]``: task done.
        rejecting: ``bool[n_q]``: task failed (default: none).
        start: The world's start state.
        max_states: Cap on product states (an integer >= 1; above 2**32 - 2, the most the
            core's 32-bit ids allow, it is that).

    Returns:
        The product; solve it with ``target=product.accepting, avoid=product.rejecting,
        start=product.start``.

    Raises:
        InvalidModelError: Letters or automaton states out of range (naming the entry),
            overlapping accepting/rejecting, or more than ``max_states`` product states.
        InvalidArgumentError: A start state or ``q0`` out of range, masks of the wrong
            shape, or an argument of the wrong type.
        MemoryError: The product's arrays could not be allocated (refused, not aborted).
        KeyboardInterrupt: On Ctrl-C during construction (polled every few milliseconds).
    """
    if not isinstance(world, MDP):
        raise InvalidArgumentError(f"world is {_show(world)}, expected an apmdp.MDP")
    letters = as_index("letter_of_state", letter_of_state, model=True)
    if letters.shape[0] != world.n_states:
        raise InvalidModelError(
            f"letter_of_state has length {letters.shape[0]}, expected {world.n_states}"
        )
    d = as_index("delta", delta, ndim=2, model=True)
    if 0 in d.shape:
        raise InvalidModelError(
            f"delta has shape {d.shape}: expected at least 1 state and 1 letter"
        )
    n_q = d.shape[0]
    acc = as_mask("accepting", accepting, n_q)
    rej = (
        np.zeros(n_q, dtype=np.bool_) if rejecting is None else as_mask("rejecting", rejecting, n_q)
    )
    ids = []
    for name, value, bound in (("q0", q0, n_q), ("start", start, world.n_states)):
        if (
            isinstance(value, bool | np.bool_)
            or not isinstance(value, int | np.integer)
            or not 0 <= value < bound
        ):
            raise InvalidArgumentError(f"{name} is {_show(value)}, out of range [0, {bound})")
        ids.append(int(value))
    cap = _integer("max_states", max_states, minimum=1, cap=_MAX_IDS)
    p = _core.build_product(world._core, letters, d, ids[0], acc, rej, ids[1], max_states=cap)
    return Product(MDP._wrap(p.mdp), p.state, p.q, p.accepting, p.rejecting)
