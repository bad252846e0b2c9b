"""The benchmark's task generator: the paper's protocol, exactly checked feasibility."""

from __future__ import annotations

import numpy as np
import pytest

import apmdp
from apmdp import worlds
from apmdp.bench import (
    HIGH_LEVELS,
    PAPER_TEMPLATES,
    REFERENCE_TEMPLATES,
    feasibility,
    generate_tasks,
    load_world,
)
from apmdp.errors import InvalidArgumentError, WorldError
from apmdp.ltl import parse


@pytest.fixture(scope="module")
def e1():
    return worlds.get("e1")


@pytest.fixture(scope="module")
def e1_tasks(e1):
    return generate_tasks(e1, 150, seed=3)


def test_tasks_follow_the_templates_and_are_distinct(e1, e1_tasks) -> None:
    assert len(e1_tasks.tasks) == 150
    assert [t.index for t in e1_tasks.tasks] == list(range(150))
    assert {t.template for t in e1_tasks.tasks} == set(PAPER_TEMPLATES)
    for t in e1_tasks.tasks:
        names = [p.name for p in t.propositions]
        assert len(set(names)) == len(names), t
        assert sorted(p.letter for p in t.propositions) == sorted(parse(t.template).propositions)
        assert parse(t.formula).propositions == frozenset(names)
        for p in t.propositions:
            kind = {0: "cell_", 1: "room_", 2: "floor_"}[p.level]
            assert p.name.startswith(kind)
            assert e1.level(p.name) == p.level  # E1: every room > 1 cell, floor > 1 room
        assert t.min_level == min(p.level for p in t.propositions)


def test_levels_are_drawn_uniformly(e1_tasks) -> None:
    counts = np.bincount([p.level for t in e1_tasks.tasks for p in t.propositions], minlength=3)
    share = counts / counts.sum()
    assert (share > 0.2).all(), counts


def test_tasks_are_feasible_and_not_satisfied_at_the_start(e1, e1_tasks) -> None:
    for t in e1_tasks.tasks:
        assert t.optimal_length >= 1
    # P-MDP with the steps objective is optimal: it must meet the generator's search.
    for t in e1_tasks.tasks[:25]:
        res = apmdp.plan(e1, t.formula, method="pmdp")
        assert res.status == "solved"
        assert res.length == t.optimal_length, t


def test_the_seed_reproduces_and_accepts_a_generator(e1) -> None:
    a = generate_tasks(e1, 20, seed=5).tasks
    b = generate_tasks(e1, 20, seed=5).tasks
    c = generate_tasks(e1, 20, seed=np.random.default_rng(5)).tasks
    d = generate_tasks(e1, 20, seed=6).tasks
    assert a == b == c
    assert a != d


def test_high_level_variant_and_reference_subset(e1) -> None:
    high = generate_tasks(e1, 60, seed=1, levels=HIGH_LEVELS)
    assert all(p.level in (1, 2) for t in high.tasks for p in t.propositions)
    ref = generate_tasks(e1, 60, seed=1, templates="reference")
    assert {t.template for t in ref.tasks} <= set(REFERENCE_TEMPLATES)
    assert len({t.template for t in ref.tasks}) == 3


def test_rejections_are_counted() -> None:
    # In the drone arena the start room's floor has only floors 1..2: many draws of
    # "!a U b" with a = the start's floor are infeasible, and "F floor_1" is satisfied.
    drone = worlds.get("drone")
    ts = generate_tasks(drone, 80, seed=0, levels=(2,), templates=["F a", "!a U b"])
    assert ts.rejected_satisfied > 0
    assert ts.rejected_infeasible > 0
    assert {t.formula for t in ts.tasks} <= {"F floor_2", "!floor_1 U floor_2"}


def test_feasibility_statuses(e1) -> None:
    assert feasibility(e1, "F room_1").status == "satisfied"
    assert feasibility(e1, "!room_1 U room_2").status == "infeasible"
    f = feasibility(e1, "F room_2")
    assert (f.status, f.length) == ("feasible", 2)
    # Room 6 holds the only way up: avoiding it makes floor 2 unreachable.
    assert feasibility(e1, "!room_6 U floor_2").status == "infeasible"
    assert feasibility(e1, "!room_5 U floor_2").status == "feasible"


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"n": 0}, "n is 0"),
        ({"n": 3, "levels": (3,)}, "levels is (3,)"),
        ({"n": 3, "templates": "mine"}, "'mine'"),
        ({"n": 3, "seed": "x"}, "seed is 'x'"),
        ({"n": 3, "templates": ["true"]}, "'true' has no letters"),
    ],
)
def test_bad_arguments_raise_named_errors(e1, kwargs, needle) -> None:
    n = kwargs.pop("n")
    with pytest.raises(InvalidArgumentError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        generate_tasks(e1, n, **kwargs)


def test_too_few_propositions_and_draw_limit() -> None:
    drone = worlds.get("drone")  # two floors: three distinct floors cannot be drawn
    with pytest.raises(InvalidArgumentError, match="too few propositions"):
        generate_tasks(drone, 1, seed=0, levels=(2,), templates=["F (a & F (b & F c))"])
    with pytest.raises(InvalidArgumentError, match="acceptable tasks in 5 draws"):
        generate_tasks(drone, 50, seed=0, levels=(2,), templates=["F a"], max_draws=5)


def test_world_specs() -> None:
    assert load_world("e1") is worlds.get("e1")
    g = load_world("grid:2x2x2:3")
    assert len(g.rooms) == 8 and len(g.floors) == 2
    assert load_world("grid:2x1x2:2:open").shape == (4, 2, 2)
    with pytest.raises(InvalidArgumentError, match="'grid:2x2'"):
        load_world("grid:2x2")
    with pytest.raises(InvalidArgumentError, match="'nowhere'"):
        load_world("nowhere")
    with pytest.raises(InvalidArgumentError, match="does not exist"):
        load_world("/nonexistent/world.toml")
    with pytest.raises(WorldError):
        load_world("grid:0x2x2:3")


def test_task_sets_round_trip_through_json(e1_tasks) -> None:
    import json

    from apmdp.bench.tasks import taskset_from_json

    back = taskset_from_json(json.loads(json.dumps(e1_tasks.to_json())))
    assert back == e1_tasks
    with pytest.raises(InvalidArgumentError, match="malformed task set"):
        taskset_from_json({"tasks": [{"index": 0}]})


@pytest.mark.parametrize(
    "world",
    [
        worlds.grid(3, 2, 3, 4),
        worlds.grid(2, 2, 2, 3, internal_walls=True),
        worlds.grid(2, 3, 3, 3, connection="stairs", internal_walls=True),
        worlds.grid(3, 3, 2, 2, connection="open"),
        worlds.grid(2, 2, 3, 3, start=(3, 3, 1)),
    ],
    ids=["shaft", "walls", "stairs", "open", "start"],
)
def test_blocks_rule_agrees_with_the_exact_search(world) -> None:
    from apmdp.bench.feasibility import feasibility
    from apmdp.bench.tasks import PAPER_TEMPLATES, blocks_feasibility, draw_propositions
    from apmdp.ltl import parse, prop

    rng = np.random.default_rng(5)
    decided = set()
    for _ in range(150):
        template = parse(PAPER_TEMPLATES[int(rng.integers(len(PAPER_TEMPLATES)))])
        props = draw_propositions(world, sorted(template.propositions), (0, 1, 2), rng)
        formula = template.substitute({p.letter: prop(p.name) for p in props})
        got = blocks_feasibility(world, formula)
        if got is not None:
            assert got == feasibility(world, formula).status, str(formula)
            decided.add(got)
    assert "feasible" in decided


def test_blocks_rule_draws_tasks_without_lengths() -> None:
    g = worlds.grid(3, 2, 3, 4)
    tasks = generate_tasks(g, 12, seed=3, feasibility="blocks")
    assert tasks.feasibility == "blocks" and len(tasks.tasks) == 12
    assert all(t.optimal_length is None for t in tasks.tasks)
    exact = generate_tasks(g, 12, seed=3, feasibility="exact")
    assert [t.formula for t in exact.tasks] == [t.formula for t in tasks.tasks]
    assert (exact.rejected_satisfied, exact.rejected_infeasible) == (
        tasks.rejected_satisfied,
        tasks.rejected_infeasible,
    )
    assert generate_tasks(g, 3, seed=3).feasibility == "exact"  # small: "auto" is exact
    import json

    from apmdp.bench.tasks import taskset_from_json

    assert taskset_from_json(json.loads(json.dumps(tasks.to_json()))) == tasks
    with pytest.raises(InvalidArgumentError, match="generated grid"):
        generate_tasks(worlds.get("e1"), 1, feasibility="blocks")
    with pytest.raises(InvalidArgumentError, match="feasibility is 'fast'"):
        generate_tasks(g, 1, feasibility="fast")
