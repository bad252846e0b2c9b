"""The slip model's CSR rows: the core's ``slip_csr`` against the numpy construction."""

from __future__ import annotations

import numpy as np
import pytest

from apmdp import _core, worlds
from apmdp.env import dynamics
from apmdp.env.actions import SLIP_ALTERNATIVES
from apmdp.errors import InvalidArgumentError

CHUNK = 1 << 18


def numpy_transition_csr(
    succ: np.ndarray, slip: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The slip model's rows in numpy (the construction the core's ``slip_csr`` replaced).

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
    parts = [_numpy_slip_chunk(succ[lo : lo + CHUNK], slip) for lo in range(0, n, CHUNK)]
    counts = np.concatenate([c for c, _, _ in parts])
    indptr = np.zeros(rows + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.concatenate([t for _, t, _ in parts])
    probs = np.concatenate([q for _, _, q in parts])
    return indptr, indices, probs


def _numpy_slip_chunk(succ: np.ndarray, slip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


@pytest.mark.parametrize("name", ["e1", "e2", "drone"])
@pytest.mark.parametrize("slip", [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0])
def test_core_rows_equal_the_numpy_construction_to_the_bit(name: str, slip: float) -> None:
    succ = worlds.get(name).successor_table()
    want = numpy_transition_csr(succ, slip)
    got = dynamics.transition_csr(succ, slip)
    for w, g in zip(want, got, strict=True):
        assert g.dtype == w.dtype
        np.testing.assert_array_equal(g, w)


def test_bad_input_is_named() -> None:
    succ = worlds.get("e1").successor_table()
    alts = [list(a) for a in SLIP_ALTERNATIVES]
    with pytest.raises(InvalidArgumentError, match=r"slip is 1\.5, expected a number in \[0, 1\]"):
        _core.slip_csr(succ, alts, 1.5)
    with pytest.raises(InvalidArgumentError, match=r"succ has 6 columns, expected one per action"):
        _core.slip_csr(succ, alts[:5], 0.1)
    bad = succ.copy()
    bad[3, 2] = succ.shape[0]
    with pytest.raises(InvalidArgumentError, match=rf"succ\[20\] is {succ.shape[0]}, out of range"):
        _core.slip_csr(bad, alts, 0.1)
    with pytest.raises(InvalidArgumentError, match=r"alternatives\[4\] names action 6"):
        _core.slip_csr(succ, [*alts[:4], [6], [0]], 0.1)
