"""The grid generator: layouts, connections, internal walls, errors."""

from __future__ import annotations

import numpy as np
import pytest

from apmdp import worlds
from apmdp.env.grid import grid
from apmdp.env.world import World
from apmdp.errors import WorldError


def test_grid_reproduces_e2():
    g = grid(3, 2, 6, 10)
    e2 = worlds.get("e2")
    assert np.array_equal(g.room_grid, e2.room_grid)
    assert g.floors == e2.floors and g.rooms == e2.rooms


def test_room_numbering_and_sizes():
    g = grid(4, 3, 2, (2, 3), connection="open")
    assert g.shape == (8, 9, 2)
    assert g.n_cells == 144
    assert g.rooms == tuple(range(1, 25))
    for x, y, z in [(1, 1, 1), (8, 9, 2), (3, 4, 1), (5, 7, 2)]:
        ix, iy = (x - 1) // 2, (y - 1) // 3
        assert g.room_of((x, y, z)) == ix + 4 * iy + 12 * (z - 1) + 1
        assert g.floor_of((x, y, z)) == z
    assert all(int(g.mask(f"room_{r}").sum()) == 6 for r in g.rooms)


@pytest.mark.parametrize("connection", ["shaft", "stairs", "open"])
@pytest.mark.parametrize("walls", [False, True])
def test_generated_worlds_are_connected(connection, walls):
    g = grid(3, 2, 3, 4, connection=connection, internal_walls=walls)
    assert g.reachable().all()
    fg = g.floor_graph()
    assert fg.pairs() == [(1, 2), (2, 1), (2, 3), (3, 2)]
    rg = g.room_graph()
    # on each floor, rooms are adjacent to their horizontal neighbours
    assert rg.adjacent(1, 2) and rg.adjacent(1, 4) and not rg.adjacent(1, 5)


def test_shaft_and_stairs_openings():
    g = grid(2, 2, 3, 3, shaft=(2, 1))
    vertical = [
        (a, b) for a, b in g.room_graph().pairs() if g.floor_of_room(a) < g.floor_of_room(b)
    ]
    assert vertical == [(2, 6), (6, 10)]
    s = grid(2, 2, 3, 3, connection="stairs")
    ceiling = s.room_grid[1::2]  # the ceiling layers
    assert [int((c > 0).sum()) for c in ceiling] == [1, 1, 1]
    assert s.is_free((6, 6, 2)) and s.is_free((1, 1, 4))
    assert s.step((6, 6, 1), "up") == (6, 6, 2)
    assert s.step((6, 6, 2), "up") == (6, 6, 3)
    assert s.step((1, 1, 3), "up") == (1, 1, 4)


def test_internal_walls_with_doors():
    g = grid(2, 2, 1, 5, connection="open", internal_walls=True)
    layer = g.room_grid[0]  # [y, x]
    # east wall of room 1 at x=5 (local 4), door in the middle (y=3)
    assert [int(layer[y - 1, 4]) for y in range(1, 6)] == [0, 0, 1, 0, 0]
    assert [int(layer[4, x - 1]) for x in range(1, 6)] == [0, 0, 1, 0, 0]
    # no wall on the world's outer border: the last column / row is cut only by the
    # wall between the two rooms it crosses
    assert (layer[:, -1] > 0).sum() == 9 and (layer[-1, :] > 0).sum() == 9
    assert g.reachable().all()
    assert g.room_graph().boundary(1, 2).tolist() == [g.index_of((5, 3, 1))]


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        ((0, 1, 1, 2), {}, "rooms_x must be a positive integer, got 0"),
        ((1, 1, 1, 2.5), {}, "room_size"),
        ((1, 1, 1, (2, 0)), {}, r"room_size\[1\]"),
        ((1, 1, 1, 2), {"connection": "ladder"}, "unknown connection 'ladder'"),
        ((2, 2, 1, 2), {"internal_walls": True}, "at least 3x3"),
        ((2, 2, 1, 3), {"shaft": (3, 1)}, r"shaft must be a \(column, row\)"),
        ((2, 2, 1, 3), {"shaft": (1, 1), "connection": "open"}, "connection is 'open'"),
        ((10**4, 10**4, 10, 10), {}, "exceeds"),
    ],
)
def test_grid_errors(args, kwargs, message):
    with pytest.raises(WorldError, match=message):
        grid(*args, **kwargs)


def test_bench_runs_at_small_sizes(capsys):
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benches" / "worlds.py"
    spec = importlib.util.spec_from_file_location("bench_worlds", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--cells", "1e3,1e4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["cells"] for r in out["rows"]] == [1000, 9000]  # 10 floors of k x k rooms of 100
    assert out["rows"][0]["build_per_cell_ratio"] == 1.0


def _reference_room_grid(rx, ry, nf, s, connection, internal_walls, shaft):
    """The room grid layer by layer, as a [Z, Y, X] array (the generator's documented layout)."""
    nx, ny = rx * s, ry * s
    base = np.zeros((ny, nx), dtype=np.int32)
    for y in range(ny):
        for x in range(nx):
            ix, iy, lx, ly = x // s, y // s, x % s, y % s
            east = lx == s - 1 and ix < rx - 1 and ly != s // 2
            north = ly == s - 1 and iy < ry - 1 and lx != s // 2
            if not (internal_walls and (east or north)):
                base[y, x] = ix + rx * iy + 1
    layers = []
    for f in range(nf):
        layer = np.where(base > 0, base + rx * ry * f, 0)
        layers.append(layer)
        if connection == "shaft":
            layers.append(np.where(base == shaft[0] + rx * (shaft[1] - 1), layer, 0))
        elif connection == "stairs":
            top = np.zeros_like(layer)
            y, x = (ny - 1, nx - 1) if f % 2 == 0 else (0, 0)
            top[y, x] = layer[y, x]
            layers.append(top)
    floors = [f + 1 for f in range(nf) for _ in range(1 if connection == "open" else 2)]
    return np.stack(layers), floors


@pytest.mark.parametrize("connection", ["shaft", "stairs", "open"])
@pytest.mark.parametrize("internal_walls", [False, True])
def test_generated_grid_equals_the_world_of_its_room_grid(connection, internal_walls) -> None:
    shaft = (2, 1)
    kw = {"shaft": shaft} if connection == "shaft" else {}
    g = grid(3, 2, 3, 4, connection=connection, internal_walls=internal_walls, **kw)
    zyx, floors = _reference_room_grid(3, 2, 3, 4, connection, internal_walls, shaft)
    ref = World(zyx.transpose(2, 1, 0), floors, name=g.name, check_reachable=False)
    assert g == ref and np.array_equal(g.room_grid, zyx) and not g.room_grid.flags.writeable
    for attr in ("room_index", "floor_index", "room_floor_index", "room_sizes", "floor_sizes"):
        a, b = getattr(g, attr), getattr(ref, attr)
        assert a.dtype == b.dtype and np.array_equal(a, b) and not a.flags.writeable, attr
    assert (g.rooms, g.floors) == (ref.rooms, ref.floors)
    assert np.array_equal(g.free_cells(), ref.free_cells())
    assert np.array_equal(g.successor_table(), ref.successor_table())
    assert g.reachable().all()  # every free cell reachable: the generator's guarantee
    for cell in [(1, 1, 1), (12, 8, 6), (4, 4, 2)]:
        assert g.is_free(cell) == ref.is_free(cell)
