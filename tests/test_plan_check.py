"""plan.check: the array replay agrees with World.step, the lasso check with holds."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import apmdp
from apmdp.env.actions import ACTIONS
from apmdp.ltl import holds, parse, prop
from apmdp.plan.check import _replayed, check, replay

E1 = apmdp.worlds.get("e1")


def walk(world: apmdp.World, rng: np.random.Generator, n: int) -> SimpleNamespace:
    """A random walk of n moves from the start (by World.step), actions as names or ids."""
    cells = [world.start]
    actions: list[object] = []
    for _ in range(n):
        a = int(rng.integers(len(ACTIONS)))
        actions.append(ACTIONS[a] if rng.random() < 0.5 else a)
        cells.append(world.step(cells[-1], a))
    return SimpleNamespace(cells=cells, actions=actions)


@pytest.mark.parametrize("seed", range(30))
def test_array_replay_agrees_with_world_step(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plan = walk(E1, rng, int(rng.integers(0, 40)))
    assert _replayed(E1, plan.cells, plan.actions) is not None and replay(E1, plan) == ""
    if plan.actions:  # tamper with one cell: both see it
        i = int(rng.integers(1, len(plan.cells)))
        x, y, z = plan.cells[i]
        plan.cells[i] = (x + 1, y, z)
        assert _replayed(E1, plan.cells, plan.actions) is None
        assert replay(E1, plan) != ""


@pytest.mark.parametrize("seed", range(20))
def test_check_agrees_with_holds_on_the_stutter_trace(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plan = walk(E1, rng, int(rng.integers(1, 30)))
    labels = [E1.label(c) for c in plan.cells]
    seen = sorted({p for x in labels for p in x if not p.startswith("cell_")})
    names = [str(rng.choice(seen)) for _ in range(3)]
    for text in ("F a", "G !a", "!a U b", "F (a & F b)", "a W (b & X c)", "G F a", "F G b"):
        f = parse(text).substitute({k: prop(n) for k, n in zip("abc", names, strict=True)})
        report = check(E1, plan, f)
        assert report.replay_ok
        assert report.ok == holds(f, labels, labels[-1:])


def test_odd_but_valid_arguments_take_the_step_by_step_replay() -> None:
    plan = walk(E1, np.random.default_rng(0), 5)
    odd = SimpleNamespace(
        cells=[np.asarray(c) for c in plan.cells], actions=[np.int64(0), *plan.actions[1:]]
    )
    odd.cells[1] = np.asarray(E1.step(plan.cells[0], 0))
    for i in range(2, len(odd.cells)):
        odd.cells[i] = np.asarray(E1.step(tuple(odd.cells[i - 1]), plan.actions[i - 1]))
    assert _replayed(E1, odd.cells, odd.actions) is None  # not plain: by World.step
    assert check(E1, odd, parse("true")).ok


@pytest.mark.parametrize("name", ["e1", "e2"])
def test_holds_at_is_the_label(name: str) -> None:
    world = apmdp.worlds.get(name)
    cells = [world.cell_at(i) for i in range(0, world.n_cells, 7)]
    labels = [world.label(c) for c in cells]
    props = sorted({p for x in labels for p in x})[:40] + sorted(world.places)
    index = world.cell_indices(np.asarray(cells))
    for p in props:
        assert world.holds_at(p, index).tolist() == [p in x for x in labels], p
    with pytest.raises(apmdp.errors.CellError, match="not in 0"):
        world.holds_at(props[0], [world.n_cells])
