"""Level-0 dynamics as flat arrays: successor table, CSR transitions, reachability.

Functions over free-cell indices (numpy, and the Rust core for reachability);
:class:`apmdp.env.world.World` calls them once and caches the results. No Python loop runs
per cell.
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

    Outcomes that land in the same cell are merged; zero-probability outcomes are dropped;
    the column indices of a row are sorted.

    Args:
        succ: int32 [n, 6], the deterministic successor table.
        slip: Slip probability in [0, 1].

    Returns:
        ``(indptr int64 [6n+1], indices int32 [nnz], probs float64 [nnz])``.
    """
    n = succ.shape[0]
    rows = n * 6
    if slip == 0.0:
        return (
            np.arange(rows + 1, dtype=np.int64),
            np.ascontiguousarray(succ.reshape(-1), dtype=np.int32),
            np.ones(rows, dtype=np.float64),
        )
    parts = [_slip_chunk(succ[lo : lo + _CHUNK], slip) for lo in range(0, n, _CHUNK)]
    counts = np.concatenate([c for c, _, _ in parts])
    indptr = np.zeros(rows + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.concatenate([t for _, t, _ in parts])
    probs = np.concatenate([q for _, _, q in parts])
    return indptr, indices, probs


_CHUNK = 1 << 18


def _slip_chunk(succ: np.ndarray, slip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entries per row, successors and probabilities of the rows of some cells.

    Every outcome of a row is encoded as ``target * 8 + position`` (position 0 = the
    intended move, then the slips), so one sort per row orders the outcomes by target and
    the probabilities follow from the positions.
    """
    n = succ.shape[0]
    rows = n * 6
    width = max(len(alts) for alts in SLIP_ALTERNATIVES) + 1
    pad = np.iinfo(np.int64).max  # sorts last, dropped below
    keys = np.full((n, 6, width), pad, dtype=np.int64)
    prob_of = np.zeros((6, width), dtype=np.float64)
    for a, alts in enumerate(SLIP_ALTERNATIVES):
        keys[:, a, 0] = succ[:, a].astype(np.int64) * 8
        prob_of[a, 0] = 1.0 - slip
        for k, b in enumerate(alts, start=1):
            keys[:, a, k] = succ[:, b].astype(np.int64) * 8 + k
            prob_of[a, k] = slip / len(alts)
    flat = np.sort(keys.reshape(rows, width), axis=1).reshape(-1)
    valid = flat != pad
    targets = flat >> 3
    row_of = np.repeat(np.arange(rows, dtype=np.int64), width)
    probs = np.where(valid, prob_of[row_of % 6, np.where(valid, flat & 7, 0)], 0.0)
    starts_mask = valid.copy()
    starts_mask[1:] &= (targets[1:] != targets[:-1]) | (row_of[1:] != row_of[:-1])
    starts = np.flatnonzero(starts_mask)
    sums = np.add.reduceat(probs, starts) if starts.size else probs[:0]
    # reduceat sums up to the next start: padding adds 0, and rows end with padding or
    # start a new group, so each sum is exactly its group's
    keep = sums > 0.0
    starts, sums = starts[keep], sums[keep]
    counts = np.bincount(row_of[starts], minlength=rows)
    return counts, targets[starts].astype(np.int32), sums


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
