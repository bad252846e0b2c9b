"""Tasks and worlds for the planner tests: the paper's five templates, ``F x & G !y``, and
small hand-built slippery worlds."""

from __future__ import annotations

import numpy as np

from apmdp.env.world import World
from apmdp.ltl import Formula, parse, prop

TEMPLATES = (
    "F a",
    "F (a & F b)",
    "F (a & F (b & F c))",
    "F a & F b",
    "!a U b",
    "F a & G !b",
)


def random_props(world, rng: np.random.Generator, k: int, *, kinds=("cell", "room", "floor")):
    """``k`` distinct random proposition names of the given kinds."""
    out: list[str] = []
    while len(out) < k:
        kind = kinds[int(rng.integers(len(kinds)))]
        if kind == "room":
            name = f"room_{world.rooms[int(rng.integers(len(world.rooms)))]}"
        elif kind == "floor":
            name = f"floor_{world.floors[int(rng.integers(len(world.floors)))]}"
        else:
            x, y, z = world.cell_at(int(rng.integers(world.n_cells)))
            name = f"cell_{x}_{y}_{z}"
        if name not in out:
            out.append(name)
    return out


def random_task(world, template: str, rng: np.random.Generator, **kw) -> Formula:
    """Instantiate ``template`` with distinct random propositions of ``world``."""
    f = parse(template)
    letters = sorted(f.propositions)
    names = random_props(world, rng, len(letters), **kw)
    return f.substitute({a: prop(n) for a, n in zip(letters, names, strict=True)})


def gauntlet_world() -> World:
    """One row between two pits (``pit``) to a goal cell: every move may slip into a pit.

    With slip, no policy completes ``F goal & G !pit`` with probability 1.
    """
    rooms = np.zeros((12, 3, 1), dtype=np.int64)
    rooms[:, 1, 0] = np.repeat([1, 2, 3], 4)
    rooms[4:8, 0, 0] = 4
    rooms[4:8, 2, 0] = 5
    return World(
        rooms,
        [1],
        start=(1, 2, 1),
        places={"goal": {"cells": [(12, 2, 1)]}, "pit": {"rooms": [4, 5]}},
        name="gauntlet",
    )
