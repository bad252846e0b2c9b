"""World API: cells, labels, levels, letters, dynamics (against brute-force references)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apmdp import World, worlds
from apmdp.env import ACTIONS, DELTAS, from_layers
from apmdp.env.actions import SLIP_ALTERNATIVES
from apmdp.errors import (
    CellError,
    DuplicateNameError,
    RoomSplitError,
    UnknownPlaceError,
    UnknownPropositionError,
    UnreachableCellsWarning,
    WorldError,
)

TWO_ROOMS = ["1 1 # 2\n1 1 1 2\n", "# # # 2\n# # # 2\n"]


def small_world(**kw):
    return from_layers(TWO_ROOMS, [1, 1], **kw)


# --------------------------------------------------------------- brute-force references


def ref_step(world, cell, a):
    x, y, z = cell
    dx, dy, dz = (int(v) for v in DELTAS[a])
    nxt = (x + dx, y + dy, z + dz)
    return nxt if world.is_free(nxt) else cell


def ref_transitions(world, slip):
    """{(cell_index, action): {successor_index: probability}} by the slip model."""
    out = {}
    for i, cell in enumerate(world.free_cells().tolist()):
        for a in range(6):
            probs = {}
            outcomes = [(a, 1.0 - slip)] + [
                (b, slip / len(SLIP_ALTERNATIVES[a])) for b in SLIP_ALTERNATIVES[a]
            ]
            for b, p in outcomes:
                j = world.index_of(ref_step(world, tuple(cell), b))
                probs[j] = probs.get(j, 0.0) + p
            out[(i, a)] = {j: p for j, p in probs.items() if p > 0}
    return out


@st.composite
def random_worlds(draw):
    nx = draw(st.integers(1, 5))
    ny = draw(st.integers(1, 4))
    nz = draw(st.integers(1, 3))
    rooms_per_layer = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rooms = rng.integers(1, rooms_per_layer + 1, size=(nx, ny, nz))
    rooms += (np.arange(nz) * rooms_per_layer)[None, None, :]
    walls = rng.random((nx, ny, nz)) < draw(st.floats(0.0, 0.5))
    rooms[walls] = 0
    if not rooms.any():
        rooms[0, 0, 0] = 1
    start = tuple(int(v) + 1 for v in np.argwhere(rooms > 0)[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreachableCellsWarning)
        return World(rooms, list(range(1, nz + 1)), start=start)


# --------------------------------------------------------------- cells and geometry


def test_cell_order_and_lookup():
    w = small_world()
    cells = w.free_cells()
    # order: z, then y, then x
    keys = [(z, y, x) for x, y, z in cells.tolist()]
    assert keys == sorted(keys)
    for i, c in enumerate(cells.tolist()):
        assert w.index_of(c) == i
        assert w.cell_at(i) == tuple(c)
    assert w.n_cells == 9
    assert w.shape == (4, 2, 2)


@pytest.mark.parametrize("bad", [(0, 1, 1), (5, 1, 1), (3, 2, 1), (1, 1), "abc", (1.0, 1, 1)])
def test_bad_cells_raise(bad):
    w = small_world()
    with pytest.raises(CellError, match="cell"):
        w.index_of(bad)


def test_cell_at_range():
    w = small_world()
    with pytest.raises(CellError, match="9"):
        w.cell_at(9)
    with pytest.raises(CellError):
        w.cell_at(-1)


def test_step_and_actions():
    w = small_world()
    assert w.step((1, 1, 1), "east") == (2, 1, 1)
    assert w.step((1, 1, 1), "west") == (1, 1, 1)  # out of bounds: stays
    assert w.step((2, 2, 1), "east") == (2, 2, 1)  # wall: stays
    assert w.step((4, 1, 1), 4) == (4, 1, 2)  # up through the opening
    with pytest.raises(WorldError, match="'jump'"):
        w.step((1, 1, 1), "jump")
    with pytest.raises(WorldError, match="6"):
        w.step((1, 1, 1), 6)
    assert ACTIONS == ("north", "south", "west", "east", "up", "down")


@settings(max_examples=40, deadline=None)
@given(random_worlds())
def test_successor_table_matches_step(world):
    succ = world.successor_table()
    assert succ.dtype == np.int32 and succ.shape == (world.n_cells, 6)
    for i, cell in enumerate(world.free_cells().tolist()):
        for a in range(6):
            expected = ref_step(world, tuple(cell), a)
            assert world.cell_at(int(succ[i, a])) == expected
            assert world.step(tuple(cell), a) == expected


@settings(max_examples=25, deadline=None)
@given(random_worlds(), st.sampled_from([0.0, 0.1, 0.5, 1.0]))
def test_transition_csr_matches_slip_model(world, slip):
    indptr, indices, probs = world.transition_csr(slip)
    assert indptr.shape == (world.n_cells * 6 + 1,)
    ref = ref_transitions(world, slip)
    for (i, a), expected in ref.items():
        row = i * 6 + a
        lo, hi = indptr[row], indptr[row + 1]
        cols = indices[lo:hi].tolist()
        assert cols == sorted(cols)
        got = dict(zip(cols, probs[lo:hi].tolist(), strict=True))
        assert got.keys() == expected.keys()
        for j, p in expected.items():
            assert got[j] == pytest.approx(p, abs=1e-12)
        assert sum(got.values()) == pytest.approx(1.0, abs=1e-12)


def test_transition_csr_default_slip_and_bad_slip():
    w = small_world(slip=0.2)
    a = w.transition_csr()
    b = w.transition_csr(0.2)
    assert a[0] is b[0]
    assert w.transition_csr(0.0)[1].shape == (w.n_cells * 6,)
    for bad in (-0.1, 1.5, float("nan"), "0.1", True):
        with pytest.raises(WorldError, match="slip"):
            w.transition_csr(bad)


def test_to_mdp_is_cached_and_matches():
    w = worlds.get("e1")
    m = w.to_mdp()
    assert m is w.to_mdp()
    assert m.n_states == 104 and m.is_deterministic
    ms = w.to_mdp(0.1)
    assert ms.n_states == 104 and not ms.is_deterministic
    assert ms.n_entries == w.transition_csr(0.1)[1].shape[0]


@settings(max_examples=30, deadline=None)
@given(random_worlds())
def test_block_graph_matches_brute_force(world):
    succ = world.successor_table()
    for graph, index, blocks in [
        (world.room_graph(), world.room_index, world.rooms),
        (world.floor_graph(), world.floor_index, world.floors),
    ]:
        expected: dict[tuple[int, int], set[int]] = {}
        for i in range(world.n_cells):
            for a in range(6):
                j = int(succ[i, a])
                ba, bb = blocks[int(index[i])], blocks[int(index[j])]
                if ba != bb:
                    expected.setdefault((ba, bb), set()).add(i)
        assert graph.pairs() == sorted(expected)
        for (ba, bb), cells in expected.items():
            assert graph.boundary(ba, bb).tolist() == sorted(cells)
            assert graph.adjacent(ba, bb) and graph.adjacent(bb, ba)
            assert bb in graph.neighbours(ba)


@settings(max_examples=30, deadline=None)
@given(random_worlds())
def test_reachable_matches_bfs(world):
    seen = {world.start}
    todo = [world.start]
    while todo:
        c = todo.pop()
        for a in range(6):
            n = world.step(c, a)
            if n not in seen:
                seen.add(n)
                todo.append(n)
    got = {world.cell_at(int(i)) for i in np.flatnonzero(world.reachable())}
    assert got == seen


def test_unreachable_regions_warn_with_size():
    layers = ["1 1 # 2 2\n1 1 # 2 2\n", "# # 3 # #\n# # # # #\n"]
    with pytest.warns(UnreachableCellsWarning, match=r"5 of 9 free cells.*2 region"):
        w = from_layers(layers, [1, 1])
    assert int(w.reachable().sum()) == 4
    with pytest.warns(
        UnreachableCellsWarning, match=r"4 cells at \(4, 1, 1\); 1 cells at \(3, 2, 2\)"
    ):
        from_layers(layers, [1, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from_layers(layers, [1, 1], check_reachable=False)


# --------------------------------------------------------------- construction errors


def test_construction_errors():
    with pytest.raises(CellError, match=r"start \(3, 2, 1\) is a wall"):
        small_world(start=(3, 2, 1))
    with pytest.raises(CellError, match="out of bounds"):
        small_world(start=(9, 1, 1))
    with pytest.raises(RoomSplitError, match="room 2 is split across floors 1, 2"):
        from_layers(TWO_ROOMS, [1, 2])
    with pytest.raises(WorldError, match="no free cell"):
        from_layers(["# #\n"], [1])
    with pytest.raises(WorldError, match="shape"):
        World(np.ones((2, 2), dtype=int), [1])
    with pytest.raises(WorldError, match="dtype"):
        World(np.ones((2, 2, 1)), [1])
    with pytest.raises(WorldError, match="room numbers"):
        World(-np.ones((2, 2, 1), dtype=int), [1])
    with pytest.raises(WorldError, match="layer floors"):
        World(np.ones((2, 2, 1), dtype=int), [1, 2])
    with pytest.raises(WorldError, match="floor 0"):
        World(np.ones((2, 2, 1), dtype=int), [0])
    with pytest.raises(WorldError, match="bad token 'x'"):
        from_layers(["1 x\n"], [1])
    with pytest.raises(WorldError, match="row y=1: 1 cells, expected 2"):
        from_layers(["1 1\n1\n"], [1])
    with pytest.raises(WorldError, match=r"2 layers but floors \[1\]"):
        from_layers(TWO_ROOMS, [1])
    with pytest.raises(WorldError, match="floors must be an integer array"):
        from_layers(TWO_ROOMS, ["a", "b"])
    with pytest.raises(WorldError, match="layer z=2 is 1x1"):
        from_layers(["1 1\n", "1\n"], [1, 1])


def test_per_cell_floors():
    rooms = np.array([[[1], [2]], [[1], [2]]])  # (X=2, Y=2, Z=1)
    floors = np.array([[[1], [2]], [[1], [2]]])
    w = World(rooms, floors)
    rooms[0, 0, 0] = 0  # the world holds its own copy
    assert w.is_free((1, 1, 1))
    rooms[0, 0, 0] = 1
    assert w.floor_of((1, 2, 1)) == 2 and w.floor_of((1, 1, 1)) == 1
    with pytest.raises(RoomSplitError, match="room 1"):
        World(rooms, np.array([[[1], [2]], [[2], [2]]]))


def test_place_errors():
    with pytest.raises(UnknownPlaceError, match="'pink_room' names room 7"):
        small_world(places={"pink_room": {"rooms": [7]}})
    with pytest.raises(UnknownPlaceError, match="floor 4"):
        small_world(places={"top": {"floors": [4]}})
    with pytest.raises(UnknownPlaceError, match=r"\(3, 2, 1\) is a wall"):
        small_world(places={"box": {"cells": [[3, 2, 1]]}})
    with pytest.raises(DuplicateNameError, match="'room_1'"):
        small_world(places={"room_1": {"rooms": [1]}})
    with pytest.raises(DuplicateNameError, match="'cell_1_1_1'"):
        small_world(places={"cell_1_1_1": {"cells": [[1, 1, 1]]}})
    with pytest.raises(WorldError, match="'Red'"):
        small_world(places={"Red": {"rooms": [1]}})
    with pytest.raises(WorldError, match="names no room"):
        small_world(places={"empty": {}})
    with pytest.raises(WorldError, match="unknown key 'room'"):
        small_world(places={"red": {"room": [1]}})
    with pytest.raises(WorldError, match="integers"):
        small_world(places={"red": {"rooms": ["1"]}})


# --------------------------------------------------------------- propositions


def test_propositions_and_check():
    w = small_world(places={"red_room": {"rooms": [1]}, "box": {"cells": [[4, 2, 2]]}})
    props = w.propositions
    assert len(props) == 2 + 2 + 1 + 9
    assert list(props)[:5] == ["box", "red_room", "room_1", "room_2", "floor_1"]
    assert "cell_4_2_2" in props and "cell_3_2_1" not in props and "cell_01_1_1" not in props
    assert "room_3" not in props and "floor_1" in props
    w.check_propositions(["red_room", "room_2", "cell_1_1_1"])
    with pytest.raises(UnknownPropositionError) as err:
        w.check_propositions(["red_room", "pink_room"])
    msg = str(err.value)
    assert msg.startswith("unknown proposition 'pink_room'; known: box, red_room, room_1..room_2")
    with pytest.raises(UnknownPropositionError, match=r"'cell_3_2_1' \(cell \(3, 2, 1\) is a wall"):
        w.check_propositions(["cell_3_2_1"])
    with pytest.raises(UnknownPropositionError, match="pink"):
        w.mask("pink")
    with pytest.raises(UnknownPropositionError, match="pink"):
        w.level("pink")


def test_masks_and_labels_agree():
    w = worlds.get("e1")
    names = [
        "red_room",
        "blue_room",
        "landmark_1",
        "third_floor",
        "room_7",
        "floor_2",
        "cell_6_4_4",
    ]
    for name in names:
        m = w.mask(name)
        for i, cell in enumerate(w.free_cells().tolist()):
            assert m[i] == (name in w.label(tuple(cell)))


def test_levels_are_computed_not_declared():
    layers = ["1 2 2 3\n", "4 4 4 #\n"]
    w = from_layers(
        layers,
        [1, 2],
        places={
            "one_cell": {"cells": [[2, 1, 1]]},
            "whole_room": {"cells": [[2, 1, 1], [3, 1, 1]]},
            "floor_by_rooms": {"rooms": [1, 2, 3]},
            "mixed": {"rooms": [1], "cells": [[2, 1, 1]]},
            "everywhere": {"floors": [1, 2]},
        },
    )
    assert w.level("one_cell") == 0
    assert w.level("whole_room") == 1
    assert w.level("floor_by_rooms") == 2
    assert w.level("mixed") == 0
    assert w.level("everywhere") == 2
    assert w.level("cell_2_1_1") == 0
    assert w.level("cell_1_1_1") == 1  # room 1 is that one cell
    assert w.level("room_1") == 1
    assert w.level("room_4") == 2  # room 4 is all of floor 2
    assert w.level("floor_1") == 2


def test_letters_vectorised():
    w = worlds.get("e1")
    props = ["red_room", "blue_room", "landmark_1", "first_floor", "red_room"]
    letters, ids = w.letters(props)
    assert ids.dtype == np.int32 and ids.shape == (104,)
    assert letters[0] == {"red_room", "first_floor"}  # letter of cell 0
    assert len(letters) == len(set(letters))
    distinct = set(props)
    for i, cell in enumerate(w.free_cells().tolist()):
        assert letters[ids[i]] == w.label(tuple(cell)) & distinct
    assert set(letters) == {w.label(tuple(c)) & distinct for c in w.free_cells().tolist()}
    letters2, ids2 = w.letters(reversed(props))
    assert ids2 is ids and letters2 == letters
    with pytest.raises(UnknownPropositionError, match="pink_room"):
        w.letters(["red_room", "pink_room"])
    empty, ids0 = w.letters([])
    assert empty == [frozenset()] and not ids0.any()


def test_letters_beyond_64_propositions():
    w = worlds.get("e2")
    props = [f"room_{r}" for r in w.rooms] + [f"cell_{x}_1_1" for x in range(1, 31)]
    letters, ids = w.letters(props)
    assert len(props) > 64
    for i in (0, 5, 17, 599, 4199):
        assert letters[ids[i]] == w.label(w.cell_at(i)) & set(props)


def test_hierarchy_accessors():
    w = worlds.get("e1")
    assert w.rooms_on_floor(2) == tuple(range(7, 13))
    assert w.floor_of_room(13) == 3
    assert [w.rooms[k] for k in w.room_index[:3]] == [1, 1, 2]
    assert np.array_equal(w.floor_index, w.room_floor_index[w.room_index])
    with pytest.raises(UnknownPlaceError, match="99"):
        w.floor_of_room(99)
    with pytest.raises(UnknownPlaceError, match="room 99"):
        w.room_graph().neighbours(99)
    assert not w.room_index.flags.writeable and not w.successor_table().flags.writeable


def test_cell_indices_match_index_of() -> None:
    from apmdp import worlds
    from apmdp.errors import WorldError

    for w in (worlds.get("e1"), worlds.grid(2, 2, 2, 3, internal_walls=True, connection="stairs")):
        nx, ny, nz = w.shape
        pts = np.array(
            [(x, y, z) for x in range(nx + 2) for y in range(ny + 2) for z in range(nz + 2)]
        )
        got = w.cell_indices(pts)
        assert got.dtype == np.int64 and got.shape == (pts.shape[0],)
        for p, g in zip(pts.tolist(), got.tolist(), strict=True):
            assert g == (w.index_of(tuple(p)) if w.is_free(tuple(p)) else -1)
        with pytest.raises(WorldError, match=r"shape \[k, 3\]"):
            w.cell_indices([1, 2, 3])
        with pytest.raises(WorldError, match="integer array"):
            w.cell_indices([[1.5, 1, 1]])


def test_letter_cache_is_lru_and_bounded_by_bytes(monkeypatch) -> None:
    from apmdp.env import labels

    w = worlds.grid(2, 2, 2, 3)
    monkeypatch.setattr(labels, "_LETTER_CACHE_BYTES", 1)  # below one labelling: keep 2
    _, a = w.letters(["room_1"])
    _, b = w.letters(["room_2"])
    assert w.letters(["room_1"])[1] is a  # a hit, now the most recent
    w.letters(["room_3"])  # evicts room_2, the least recently used
    assert w.letters(["room_1"])[1] is a
    assert w.letters(["room_2"])[1] is not b
    lay = w.letter_layout(["room_2", "cell_1_1_1"])
    assert lay.letters == tuple(w.letters(["room_2", "cell_1_1_1"])[0])


@pytest.mark.parametrize("built", [False, True])
def test_successors_and_room_cells_without_world_sized_arrays(built) -> None:
    from apmdp.errors import CellError, UnknownPlaceError

    for w in (
        worlds.grid(2, 2, 2, 3, internal_walls=True, connection="stairs"),
        worlds.grid(3, 2, 2, 4, connection="open"),
        worlds.grid(2, 3, 2, 3),
    ):
        idx = np.arange(w.n_cells)[::-1]
        if built:
            w.successor_table()
        got = w.successors(idx)
        assert got.dtype == np.int32 and np.array_equal(got, w.successor_table()[idx])
        for k in range(len(w.rooms)):
            cells = w.room_cells(k)
            assert np.array_equal(cells, np.flatnonzero(w.room_index == k))
            assert not cells.flags.writeable
        with pytest.raises(CellError):
            w.successors([w.n_cells])
        with pytest.raises(UnknownPlaceError):
            w.room_cells(len(w.rooms))


@pytest.mark.parametrize("chunk", [1, 7, 50, 1 << 20])
def test_successor_rows_without_the_table(chunk) -> None:
    for w in (
        worlds.grid(2, 2, 3, 3, connection="stairs", internal_walls=True),
        worlds.grid(3, 2, 2, 3, connection="open"),
        worlds.grid(2, 3, 3, 4),
    ):
        n = w.n_cells
        rows = [w._successor_rows(lo, min(lo + chunk, n)) for lo in range(0, n, chunk)]
        assert w._succ is None and w._slab is None  # no table built, the slab dropped
        assert np.array_equal(np.concatenate(rows), w.successor_table())
        assert w._successor_rows(3, 9).dtype == np.int32


def test_block_graphs_need_no_successor_table() -> None:
    w = worlds.grid(3, 2, 3, 4)
    edges = w.room_graph().edges
    assert w._succ is None
    fresh = worlds.grid(3, 2, 3, 4)
    fresh.successor_table()
    assert np.array_equal(edges, fresh.room_graph().edges)
    assert w.room_graph().pairs() == fresh.room_graph().pairs()
