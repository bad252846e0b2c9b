"""Careless arguments at the Python API: plan(), check() and World (issue 12, defect 7).

Every bad argument raises the project's typed error (a ValueError subclass) whose message
names the value; nothing is rounded, coerced from a string or read as a truth value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import apmdp
from apmdp import World, worlds
from apmdp.errors import (
    CellError,
    InvalidArgumentError,
    UnknownPlaceError,
    UnknownPropositionError,
    WorldError,
)
from apmdp.plan import check
from apmdp.plan.check import replay

TASK = "F landmark_3"


@pytest.fixture(scope="module")
def e1() -> World:
    return worlds.get("e1")


def small(**kwargs: Any) -> World:
    return World(np.ones((2, 2, 1), dtype=np.int32), [1], **kwargs)


# -- plan(): the start ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "shown"),
    [
        ((1.9999, 1, 1), "(1.9999, 1, 1)"),  # was silently (1, 1, 1)
        ((1.0, 1, 1), "(1.0, 1, 1)"),
        ((math.inf, 1, 1), "(inf, 1, 1)"),  # was OverflowError
        ((math.nan, 1, 1), "(nan, 1, 1)"),
        (("1", 1, 1), "('1', 1, 1)"),
        ("111", "'111'"),  # was the cell (1, 1, 1), one character each
        ((True, 1, 1), "(True, 1, 1)"),
        (np.array([1.5, 1.0, 1.0]), "array([1.5, 1. , 1. ])"),
        ((1, 1), "(1, 1)"),
        ((1, 1, 1, 1), "(1, 1, 1, 1)"),
        (5, "5"),
        ({1: 2}, "{1: 2}"),
        ((10**5000, 1, 1, 1), "a tuple"),  # never written out in 5000 digits
    ],
)
def test_plan_refuses_a_start_that_is_not_three_integers(e1: World, start: Any, shown: str) -> None:
    with pytest.raises(CellError) as info:
        apmdp.plan(e1, TASK, start=start)
    message = str(info.value)
    assert message == f"start {shown} is not a cell (x, y, z) of three integers"


def test_plan_start_out_of_bounds_names_it(e1: World) -> None:
    with pytest.raises(CellError, match=r"start \(1180591620717411303424, 1, 1\) is out of bounds"):
        apmdp.plan(e1, TASK, start=(2**70, 1, 1))
    with pytest.raises(CellError, match=r"start \(a 5001-digit number, 1, 1\) is out of bounds"):
        apmdp.plan(e1, TASK, start=[10**5000, 1, 1])


def test_plan_accepts_integer_starts(e1: World) -> None:
    expected = apmdp.plan(e1, TASK, start=(2, 4, 1)).cells
    for start in ([2, 4, 1], np.array([2, 4, 1]), (np.int64(2), np.int32(4), np.uint8(1))):
        res = apmdp.plan(e1, TASK, start=start)
        assert res.cells == expected
        assert all(type(v) is int for v in res.cells[0])


# -- plan(): the world, the task and the options -----------------------------------------------


def test_plan_refuses_what_is_not_a_world() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^world is None, expected an apmdp World$"):
        apmdp.plan(None, TASK)
    with pytest.raises(InvalidArgumentError, match=r"world is a str 'e1'.*worlds\.get\('e1'\)"):
        apmdp.plan("e1", TASK)
    with pytest.raises(InvalidArgumentError, match="world is a dict"):
        apmdp.plan({"rooms": []}, TASK)


@pytest.mark.parametrize(
    ("task", "shown"), [(None, "NoneType None"), (5, "int 5"), (b"F red_room", "bytes b'F")]
)
def test_plan_refuses_what_is_not_a_task(e1: World, task: Any, shown: str) -> None:
    with pytest.raises(InvalidArgumentError, match="a task is LTL text") as info:
        apmdp.plan(e1, task)
    assert shown in str(info.value)


def test_plan_task_message_is_bounded(e1: World) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        apmdp.plan(e1, list(range(100_000)))
    assert len(str(info.value)) < 400


def test_task_refuses_what_is_not_a_world_or_a_task(e1: World) -> None:
    with pytest.raises(InvalidArgumentError, match=r"world is a str 'e1'.*worlds\.get\('e1'\)"):
        apmdp.task("e1", TASK)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match=r"a task is LTL text.*int 5"):
        apmdp.task(e1, 5)  # type: ignore[arg-type]
    task = apmdp.task(e1, TASK)
    for bad in (-1, 10**30, 2.0, "1", False, np.int64(task.n_states)):
        with pytest.raises(InvalidArgumentError, match="start_state is"):
            apmdp.plan(e1, task, start_state=bad)  # type: ignore[arg-type]
    assert apmdp.plan(e1, task, start_state=np.int64(task.q_after(e1.start_index))).solved


@pytest.mark.parametrize(
    ("option", "value", "shown"),
    [
        ("method", None, "method is None"),
        ("method", ["apmdp"], "method is ['apmdp']"),
        ("method", {}, "method is {}"),
        ("objective", 1, "objective is 1"),
        ("level_rule", 0, "level_rule is 0"),
        ("refine", None, "refine is None"),
        ("slip", "0.1", "slip is '0.1'"),
        ("slip", -0.1, "slip is -0.1"),
        ("slip", math.nan, "slip is nan"),
        ("slip", math.inf, "slip is inf"),
        ("slip", True, "slip is True"),
        ("slip", 0.7, "slip is 0.7"),
        ("max_paths", True, "max_paths is True"),
        ("max_paths", 0, "max_paths is 0"),
        ("max_paths", 2.0, "max_paths is 2.0"),
        ("max_paths", "10", "max_paths is '10'"),
        ("max_plan_steps", 2**64, "max_plan_steps is 18446744073709551616"),  # OverflowError
        ("max_plan_steps", False, "max_plan_steps is False"),
        ("max_plan_steps", -1, "max_plan_steps is -1"),
        ("landmarks", "no", "landmarks is 'no'"),  # was read as True
        ("landmarks", 0, "landmarks is 0"),
        ("check_plan", "no", "check_plan is 'no'"),
        ("check_plan", None, "check_plan is None"),
    ],
)
def test_plan_refuses_bad_options(e1: World, option: str, value: Any, shown: str) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        apmdp.plan(e1, TASK, **{option: value})
    assert str(info.value).startswith(shown), str(info.value)


def test_plan_accepts_numpy_numbers_and_bools(e1: World) -> None:
    base = apmdp.plan(e1, TASK)
    res = apmdp.plan(
        e1,
        TASK,
        slip=np.float64(0.0),
        max_paths=np.int64(50),
        max_plan_steps=np.int32(500),
        landmarks=np.bool_(True),
        check_plan=np.bool_(True),
    )
    assert res.cells == base.cells
    slippery = apmdp.plan(e1, TASK, slip=np.float32(0.1))
    assert slippery.solved and slippery.policy is not None


# -- check() and replay() ----------------------------------------------------------------------


def test_check_refuses_arguments_of_the_wrong_type(e1: World) -> None:
    res = apmdp.plan(e1, TASK)
    with pytest.raises(InvalidArgumentError, match="world is None"):
        check(None, res, TASK)
    with pytest.raises(InvalidArgumentError, match="plan is None"):
        check(e1, None, TASK)
    with pytest.raises(InvalidArgumentError, match="formula is None"):
        check(e1, res, None)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="plan is 'abc'"):
        replay(e1, "abc")


def test_check_does_not_round_a_plan_cell(e1: World) -> None:
    res = apmdp.plan(e1, TASK)
    assert check(e1, res, TASK).ok

    class Forged:
        def __init__(self) -> None:
            self.cells = [(1.9999, 1, 1), *res.cells[1:]]
            self.actions = res.actions

    report = check(e1, Forged(), TASK)
    assert not report.ok
    assert report.reason == "cell 0 of the plan, (1.9999, 1, 1), is not three integers"


# -- World -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "needle"),
    [
        ({"start": (1.0, 1, 1)}, CellError, "start (1.0, 1, 1) is not a cell"),
        ({"slip": "0.1"}, WorldError, "slip must be a number in [0, 1], got '0.1'"),
        ({"slip": math.nan}, WorldError, "got nan"),
        ({"slip": -0.5}, WorldError, "got -0.5"),
        ({"slip": True}, WorldError, "got True"),
        ({"places": [1]}, WorldError, "places must be a mapping of names to places, got list"),
        ({"places": "red_room"}, WorldError, "got str 'red_room'"),
        ({"check_reachable": "no"}, WorldError, "check_reachable must be a bool, got 'no'"),
        ({"name": 5}, WorldError, "world name must be a non-empty string, got 5"),
    ],
)
def test_world_refuses_bad_arguments(kwargs: dict[str, Any], error: type, needle: str) -> None:
    with pytest.raises(error) as info:
        small(**kwargs)
    assert needle in str(info.value)


def test_world_accepts_numpy_numbers() -> None:
    assert small(slip=np.float32(0.25)).slip == pytest.approx(0.25)
    assert small(slip=np.int64(0)).slip == 0.0
    assert small(start=np.array([2, 2, 1])).start == (2, 2, 1)


def test_world_methods_refuse_loose_types(e1: World) -> None:
    with pytest.raises(CellError, match=r"cell \(1\.5, 1, 1\) is not a cell"):
        e1.index_of((1.5, 1, 1))
    with pytest.raises(CellError, match="cell None is not a cell"):
        e1.room_of(None)  # type: ignore[arg-type]
    with pytest.raises(CellError, match=r"cell index 1\.0 is not in"):
        e1.cell_at(1.0)  # type: ignore[arg-type]
    with pytest.raises(UnknownPlaceError, match=r"has no room 1\.0"):
        e1.floor_of_room(1.0)  # type: ignore[arg-type]
    with pytest.raises(UnknownPlaceError, match="has no room True"):
        e1.floor_of_room(True)
    with pytest.raises(UnknownPlaceError, match="has no floor True"):
        e1.rooms_on_floor(True)
    assert e1.floor_of_room(np.int64(6)) == 1
    with pytest.raises(WorldError, match="unknown action True"):
        e1.step((1, 1, 1), True)  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="props must be a proposition name or an iterable"):
        e1.letters(None)  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="names must be a proposition name or an iterable"):
        e1.check_propositions(5)  # type: ignore[arg-type]
    with pytest.raises(UnknownPropositionError, match="unknown proposition 5"):
        e1.letters([5])  # type: ignore[list-item]
    with pytest.raises(WorldError, match="free_cells: lo must be an integer, got 'a'"):
        e1.free_cells("a")  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="slip must be a number in"):
        e1.to_mdp("0.1")  # type: ignore[arg-type]
    with pytest.raises(WorldError, match="slip must be in"):
        e1.transition_csr(-1.0)
