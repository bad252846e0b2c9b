"""The world's one hierarchy: the level rule against a brute-force reference, the views."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apmdp import World, worlds
from apmdp.errors import UnreachableCellsWarning, WorldError


@st.composite
def worlds_and_masks(draw: st.DrawFn) -> tuple[World, np.ndarray]:
    nx, ny, nz = draw(st.integers(1, 5)), draw(st.integers(1, 4)), draw(st.integers(1, 3))
    per = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rooms = rng.integers(1, per + 1, size=(nx, ny, nz)) + (np.arange(nz) * per)[None, None, :]
    rooms[rng.random((nx, ny, nz)) < 0.3] = 0
    if not rooms.any():
        rooms[0, 0, 0] = 1
    start = tuple(int(v) + 1 for v in np.argwhere(rooms > 0)[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreachableCellsWarning)
        w = World(rooms, list(range(1, nz + 1)), start=start)
    # A union of whole rooms, of whole floors, or anything: each level is exercised.
    kind = draw(st.sampled_from(["cells", "rooms", "floors"]))
    if kind == "rooms":
        mask = (rng.random(len(w.rooms)) < 0.5)[w.room_index]
    elif kind == "floors":
        mask = (rng.random(len(w.floors)) < 0.5)[w.floor_index]
    else:
        mask = rng.random(w.n_cells) < 0.5
    return w, mask


def _brute_level(w: World, mask: np.ndarray) -> int:
    """The highest level on whose every block ``mask`` is constant (sets of values)."""
    level = 0
    for k, index in enumerate([w.room_index, w.floor_index], start=1):
        values: dict[int, set[bool]] = {}
        for i in range(w.n_cells):
            values.setdefault(int(index[i]), set()).add(bool(mask[i]))
        if all(len(v) == 1 for v in values.values()):
            level = k
    return level


@settings(max_examples=60, deadline=None)
@given(worlds_and_masks())
def test_level_rule_matches_brute_force(case: tuple[World, np.ndarray]) -> None:
    w, mask = case
    h = w.hierarchy
    assert h.level_of(mask) == _brute_level(w, mask)
    for level in range(h.top + 1):
        assert h.determines(level, mask) == (level <= _brute_level(w, mask))
    assert h.highest(lambda level: h.determines(level, mask)) == h.level_of(mask)


def test_one_hierarchy_per_world_and_views() -> None:
    w = worlds.get("e2")
    h = w.hierarchy
    assert w.hierarchy is h and h.top == 2
    assert w.room_graph() is h.graph(1) and w.floor_graph() is h.graph(2)
    g = h.graph(1)
    assert g.block_of_cell is w.room_index and g.blocks == w.rooms
    # The planner's padded table and the world's edges describe the same adjacency.
    for a in range(g.n_blocks):
        row = g.table[a, : int(g.degree[a])].tolist()
        assert row == sorted(row) and (g.table[a, int(g.degree[a]) :] == a).all()
        assert [w.rooms[b] for b in row] == list(g.neighbours(w.rooms[a]))
    # The representative is each block's lowest cell; parents nest rooms in floors.
    for a in range(g.n_blocks):
        assert int(g.representative[a]) == int(np.flatnonzero(w.room_index == a)[0])
    assert g.parent is not None
    assert np.array_equal(g.parent, w.room_floor_index)
    # World.level is the hierarchy's rule on the proposition's mask.
    for name in ["room_3", "floor_2", "cell_5_5_1", *sorted(w.places)]:
        assert w.level(name) == h.level_of(w.mask(name))


def test_bad_level_is_refused() -> None:
    h = worlds.get("e1").hierarchy
    for bad in (0, 3, -1):
        with pytest.raises(WorldError, match="no block graph"):
            h.graph(bad)


@pytest.mark.parametrize("chunk", [7, 1 << 20])
def test_representatives_are_the_lowest_cells_chunk_by_chunk(monkeypatch, chunk: int) -> None:
    from apmdp.env import hierarchy as module

    monkeypatch.setattr(module, "MOVE_CHUNK", chunk)
    for name in ("e1", "e2"):
        w = worlds.get(name)
        h = w.hierarchy
        for level in range(1, h.top + 1):
            g = h.graph(level)
            boc = np.asarray(g.block_of_cell)
            lowest = [int(np.flatnonzero(boc == b)[0]) for b in range(g.n_blocks)]
            assert g._lowest_cells().tolist() == lowest
            assert g.representative.tolist() == lowest
