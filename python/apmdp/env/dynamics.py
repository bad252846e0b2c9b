"""Level-0 dynamics as flat arrays: successor table, CSR transitions, reachability.

Functions over free-cell indices (numpy, and the Rust core for the slip model's rows and
for reachability); :class:`apmdp.env.world.World` calls them once and caches the results.
No Python loop runs per cell.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from apmdp.env.actions import DELTAS, SLIP_ALTERNATIVES

if TYPE_CHECKING:
    from apmdp.mdp import MDP

__all__ = ["components", "reachable", "successor_table", "transition_csr"]


def successor_table(lin: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """Deterministic successor of every free cell under every action.

    Uses an index grid padded with a wall border, so that no bounds test is needed.

    Args:
        lin: int64 [n], linear index ``z*X*Y + y*X + x`` (0-based) of each free cell, sorted.
        shape: (X, Y, Z).

    Returns:
        int32 [n, 6]: successor free-cell index per action (in :data:`ACTIONS` order); a
        move into a wall or out of bounds stays.
    """
    nx, ny, nz = shape
    n = lin.shape[0]
    px, py = nx + 2, ny + 2
    padded = np.full(px * py * (nz + 2), -1, dtype=np.int32)
    dt = np.int32 if padded.shape[0] < 2**31 else np.int64
    offsets = np.array([dx + dy * px + dz * px * py for dx, dy, dz in DELTAS.tolist()], dtype=dt)
    out = np.empty((n, 6), dtype=np.int32)

    def padded_index(lo: int, hi: int) -> np.ndarray:
        # (z+1)*px*py + (y+1)*px + (x+1), written from the unpadded v = z*nx*ny + y*nx + x.
        v = lin[lo:hi].astype(dt)
        z, y = np.divmod(v // nx, ny)
        return v + 2 * y + z * (2 * (nx + ny + 2)) + (px * py + nx + 3)

    # In chunks of cells: the temporaries stay small (a 10^8-cell world's int64 coordinate
    # arrays would be 800 MB each) and in cache.
    for lo in range(0, n, _SUCC_CHUNK):
        hi = min(lo + _SUCC_CHUNK, n)
        padded[padded_index(lo, hi)] = np.arange(lo, hi, dtype=np.int32)
    for lo in range(0, n, _SUCC_CHUNK):
        hi = min(lo + _SUCC_CHUNK, n)
        target = padded[padded_index(lo, hi)[:, None] + offsets[None, :]]
        own = np.arange(lo, hi, dtype=np.int32)[:, None]
        out[lo:hi] = np.where(target >= 0, target, own)
    return out


_SUCC_CHUNK = 1 << 18


def transition_csr(succ: np.ndarray, slip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Probabilistic transitions under the slip model, as CSR rows ``cell * 6 + action``.

    One call into the Rust core (``slip_csr``): an action reaches its move with
    probability ``1 - slip`` and each of its :data:`SLIP_ALTERNATIVES` with
    ``slip / len(alternatives)``; outcomes that land in the same cell are merged,
    zero-probability outcomes are dropped, the column indices of a row are sorted.

    Args:
        succ: int32 [n, 6], the deterministic successor table.
        slip: Slip probability in [0, 1].

    Returns:
        ``(indptr int64 [6n+1], indices int32 [nnz], probs float64 [nnz])``.
    """
    from apmdp import _core

    table = np.ascontiguousarray(succ, dtype=np.int32)
    return _core.slip_csr(table, [list(alts) for alts in SLIP_ALTERNATIVES], float(slip))


def reachable(succ: np.ndarray, start: int, *, mdp: MDP | None = None) -> np.ndarray:
    """Free cells reachable from ``start`` (one breadth-first search in the Rust core).

    Args:
        succ: int32 [n, 6] successor table (slip moves are moves of other actions, so this
            is also reachability under any slip).
        start: Free-cell index of the start.
        mdp: The same table as an :class:`apmdp.MDP`, when the caller has one (then no
            model is built here; otherwise an int32 table is read in place).

    Returns:
        bool [n].
    """
    from apmdp.mdp import MDP

    model = MDP.from_successors(succ) if mdp is None else mdp
    return model.forward_reachable(int(start))


def components(succ: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Connected components of the cells in ``mask`` (moves are symmetric between free cells).

    Label propagation with pointer jumping: each round takes the minimum label over the
    neighbours inside the mask, then follows labels to their labels.

    Args:
        succ: int32 [n, 6] successor table.
        mask: bool [n], the cells to label.

    Returns:
        int64 [k] labels of the masked cells (in index order); equal labels = same component.
    """
    idx = np.flatnonzero(mask)
    local = np.full(succ.shape[0], -1, dtype=np.int64)
    local[idx] = np.arange(idx.size)
    nb = local[succ[idx]]
    nb = np.where(nb >= 0, nb, np.arange(idx.size)[:, None])
    labels = np.arange(idx.size, dtype=np.int64)
    while True:
        new = np.minimum(labels, labels[nb].min(axis=1))
        new = new[new]
        if np.array_equal(new, labels):
            return labels
        labels = new
