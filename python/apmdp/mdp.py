"""The :class:`MDP`: a finite MDP validated and held by the Rust core.

Build once, solve many: an MDP is converted and checked once; every :func:`apmdp.solve`
on it passes only per-call masks (target, avoid) and a start state.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from apmdp import _core as _native
from apmdp._arrays import as_float, as_index, as_mask
from apmdp.errors import InvalidArgumentError, InvalidModelError

__all__ = ["MDP"]


class MDP:
    """A finite MDP in CSR form: states -> action rows -> successors with probabilities.

    The rows of state ``s`` are ``state_ptr[s]:state_ptr[s+1]``; the entries of row ``r`` are
    ``row_ptr[r]:row_ptr[r+1]`` in ``col`` (successor states) and ``prob``. An action of a
    state is its row's index among the state's rows. Validation (each rule raises
    :class:`~apmdp.errors.InvalidModelError` naming the row and the values): pointers start
    at 0, are monotone and end at the length of the array they index; every state has a row
    and every row an entry; successors lie in ``[0, n_states)``; probabilities are finite, in
    ``[0, 1]`` and sum to 1 within 1e-9 per row; costs are finite. Zero-probability entries
    are dropped.

    Args:
        state_ptr: Row range of each state, ``n_states + 1`` integers.
        row_ptr: Entry range of each row, ``n_rows + 1`` integers.
        col: Successor of each entry.
        prob: Probability of each entry.
        cost: Optional per-row cost (default 1 per row: the ``steps`` objective counts
            actions).

    Example:
        >>> import numpy as np, apmdp
        >>> mdp = apmdp.MDP([0, 1, 2], [0, 2, 3], [0, 1, 1], [0.5, 0.5, 1.0])
        >>> mdp.n_states, mdp.n_rows
        (2, 2)
    """

    __slots__ = ("_core",)
    _core: _native.Mdp

    def __init__(
        self,
        state_ptr: ArrayLike,
        row_ptr: ArrayLike,
        col: ArrayLike,
        prob: ArrayLike,
        *,
        cost: ArrayLike | None = None,
    ) -> None:
        self._core = _native.Mdp.from_csr(
            as_index("state_ptr", state_ptr, model=True),
            as_index("row_ptr", row_ptr, model=True),
            as_index("col", col, model=True),
            as_float("prob", prob, model=True),
            None if cost is None else as_float("cost", cost, model=True),
        )

    @classmethod
    def _wrap(cls, core: _native.Mdp) -> MDP:
        self = cls.__new__(cls)
        self._core = core
        return self

    @classmethod
    def from_successors(cls, table: ArrayLike, *, cost: ArrayLike | None = None) -> MDP:
        """A deterministic MDP from a successor table, stored compactly (no probabilities).

        Args:
            table: ``int[n_states, n_actions]``: action ``a`` in state ``s`` moves to
                ``table[s, a]`` with probability 1.
            cost: Optional costs, ``[n_states, n_actions]`` or flat ``n_states * n_actions``.

        Returns:
            The MDP; row ``s * n_actions + a`` is action ``a`` of state ``s``.

        Raises:
            InvalidModelError: A successor out of range (naming the row), an empty table or
                a bad cost.
            KeyboardInterrupt: On Ctrl-C while a large table is checked.
        """
        t32 = _table32(table)
        t: NDArray[np.int32] | NDArray[np.int64] = (
            as_index("table", table, ndim=2, model=True) if t32 is None else t32
        )
        if t.shape[0] == 0 or t.shape[1] == 0:
            raise InvalidModelError(
                f"table has shape {t.shape}: expected at least 1 state and 1 action"
            )
        return cls._wrap(_native.Mdp.from_successors(t, _flat_cost(cost)))

    @classmethod
    def from_dense(cls, transition: ArrayLike, *, cost: ArrayLike | None = None) -> MDP:
        """An MDP from a dense array ``P[s, a, s']`` (small models, tests, examples).

        Args:
            transition: ``float[n_states, n_actions, n_states]``; every ``P[s, a]`` a
                distribution.
            cost: Optional costs ``[n_states, n_actions]`` (or flat).

        Returns:
            The MDP in CSR form (zero entries dropped, every state has ``n_actions`` rows).

        Raises:
            InvalidModelError: A malformed array or a row that is not a distribution.
        """
        try:
            p = np.asarray(transition, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InvalidModelError(f"transition is not an array of numbers: {e}") from None
        if p.ndim != 3 or p.shape[0] != p.shape[2] or 0 in p.shape:
            raise InvalidModelError(f"transition has shape {p.shape}, expected (n, n_actions, n)")
        n, k, _ = p.shape
        flat = p.reshape(n * k, n)
        nz = (flat != 0) | ~np.isfinite(flat)
        counts = nz.sum(axis=1)
        if (counts == 0).any():
            r = int(np.flatnonzero(counts == 0)[0])
            raise InvalidModelError(f"row {r} (state {r // k}, action {r % k}) has no successors")
        rows, cols = np.nonzero(nz)
        row_ptr = np.concatenate([[0], np.cumsum(counts)])
        state_ptr = np.arange(0, n * k + 1, k)
        return cls(state_ptr, row_ptr, cols, flat[rows, cols], cost=_flat_cost(cost))

    @property
    def n_states(self) -> int:
        """Number of states."""
        return self._core.n_states

    @property
    def n_rows(self) -> int:
        """Number of state-action rows."""
        return self._core.n_rows

    @property
    def n_entries(self) -> int:
        """Number of stored (nonzero) successor entries."""
        return self._core.n_entries

    @property
    def is_deterministic(self) -> bool:
        """Whether the MDP is stored as a successor table."""
        return self._core.is_deterministic

    @property
    def n_actions(self) -> int | None:
        """Actions per state of a successor table; ``None`` for CSR models."""
        return self._core.n_actions

    @property
    def cost(self) -> NDArray[np.float64] | None:
        """Per-row costs (a copy), or ``None`` when every row costs 1."""
        return self._core.cost()

    def successors(self) -> NDArray[np.int64] | None:
        """The successor table ``[n_states, n_actions]`` of a deterministic MDP, else None."""
        s = self._core.successors()
        k = self._core.n_actions
        return None if s is None or k is None else s.reshape(-1, k)

    def to_csr(
        self,
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """The CSR arrays ``(state_ptr, row_ptr, col, prob)``, whatever the storage."""
        return self._core.to_csr()

    def forward_reachable(self, start: int, terminal: ArrayLike | None = None) -> NDArray[np.bool_]:
        """The states reachable from ``start`` through non-terminal states.

        Args:
            start: The start state.
            terminal: Optional bool mask of states that are reached but not left (default:
                none).

        Returns:
            bool[n_states]; terminal states reached are included.

        Raises:
            InvalidArgumentError: A start out of range or a mask of the wrong length or
                type (the message names it).
            KeyboardInterrupt: On Ctrl-C.
        """
        s = _state("start", start, self.n_states)
        term = None if terminal is None else as_mask("terminal", terminal, self.n_states)
        return self._core.forward_reachable(s, term)

    def backward_reachable(self, target: ArrayLike, through: ArrayLike) -> NDArray[np.bool_]:
        """The states that reach a ``target`` state moving only through ``through`` states.

        A state is included when it is a target, or when it is a ``through`` state with a
        row reaching an included state with positive probability.

        Args:
            target: Bool mask of target states.
            through: Bool mask of the states that may be crossed (the "stay" set).

        Returns:
            bool[n_states], targets included.

        Raises:
            InvalidArgumentError: A mask of the wrong length or type.
            KeyboardInterrupt: On Ctrl-C.
        """
        n = self.n_states
        return self._core.backward_reachable(
            as_mask("target", target, n), as_mask("through", through, n)
        )

    def completable(self, edges: Sequence[tuple[ArrayLike, ArrayLike]]) -> list[NDArray[np.bool_]]:
        """Backward along a path of ``(goal, stay)`` edges: where its rest can be completed.

        ``out[i]`` holds the states from which edges ``i, i + 1, ...`` can all be taken in
        turn (graph reachability, no value iteration); ``out[len(edges)]`` is every state.
        For edge ``i``, ``W = backward_reachable(goal_i & out[i + 1], stay_i)``, and
        ``out[i]`` holds the states with a successor in ``W`` (the state itself was already
        read: the next one must be in ``W``). One call into the core for the whole path.

        Args:
            edges: Per edge, bool masks ``(goal, stay)`` over the states.

        Returns:
            ``len(edges) + 1`` bool masks.

        Raises:
            InvalidArgumentError: A mask of the wrong length or type (naming the edge).
            KeyboardInterrupt: On Ctrl-C.
        """
        n = self.n_states
        masks = [
            (as_mask(f"edge {i}: goal", g, n), as_mask(f"edge {i}: stay", s, n))
            for i, (g, s) in enumerate(edges)
        ]
        return self._core.completable(masks)

    def __repr__(self) -> str:
        kind = f"deterministic, {self.n_actions} actions" if self.is_deterministic else "CSR"
        return f"MDP({self.n_states} states, {self.n_rows} rows, {kind})"

    def __reduce__(self) -> Any:
        raise TypeError("MDP objects are not picklable; rebuild them from their arrays")


def _table32(table: Any) -> NDArray[np.int32] | None:
    """``table`` if it is a contiguous 2-d int32 array (the core reads it in place)."""
    if (
        isinstance(table, np.ndarray)
        and table.dtype == np.int32
        and table.ndim == 2
        and table.flags.c_contiguous
    ):
        return table
    return None


def _state(name: str, value: Any, n: int) -> int:
    """``value`` as a state index in ``[0, n)`` (a Python or numpy integer, not a bool)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentError(f"{name} is {value!r:.80}, expected a state index")
    if not 0 <= int(value) < n:
        raise InvalidArgumentError(f"{name} is {int(value)}, out of range [0, {n})")
    return int(value)


def _flat_cost(cost: ArrayLike | None) -> NDArray[np.float64] | None:
    """Per-row costs given per state and action (``[n_states, n_actions]``) or flat."""
    if cost is None:
        return None
    try:
        c = np.asarray(cost, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidModelError(f"cost is not an array of numbers: {e}") from None
    return as_float("cost", c.reshape(-1), model=True)
