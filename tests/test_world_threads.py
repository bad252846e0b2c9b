"""Worlds shared by threads: the lazily built pieces are built once and read correctly."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import numpy as np

from apmdp import worlds


def test_successor_rows_from_many_threads_equal_the_table() -> None:
    # Chunks of different z-layers read at once: each call must index its own layers'
    # grid, whatever another thread keeps in the world meanwhile.
    expected = worlds.grid(4, 4, 6, 6).successor_table()
    world = worlds.grid(4, 4, 6, 6)  # a fresh world: its table is not built
    n = world.n_cells
    bounds = np.linspace(0, n, 13, dtype=int)
    chunks = [(int(a), int(b)) for a, b in pairwise(bounds)] * 8
    with ThreadPoolExecutor(max_workers=8) as pool:
        rows = list(pool.map(lambda c: world._successor_rows(*c), chunks))
    for (lo, hi), got in zip(chunks, rows, strict=True):
        np.testing.assert_array_equal(got, expected[lo:hi])


def test_hierarchy_is_built_once_for_threads_asking_together() -> None:
    world = worlds.grid(3, 3, 4, 5)
    with ThreadPoolExecutor(max_workers=8) as pool:
        got = list(pool.map(lambda _: world.hierarchy, range(32)))
    assert all(h is got[0] for h in got)
