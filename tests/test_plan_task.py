"""Task: its methods refuse bad cells and states; a Task on another world is a bound copy."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import apmdp
from apmdp import World, worlds
from apmdp.errors import CellError, InvalidArgumentError
from apmdp.plan.task import Task


@pytest.fixture(scope="module")
def e1() -> World:
    return worlds.get("e1")


@pytest.fixture(scope="module")
def task(e1: World) -> Task:
    return apmdp.task(e1, "F (room_5 & F room_9)")


# -- #2: cells and states are checked, never wrapped, rounded or cut ------------------------
BAD_CELLS: list[tuple[object, str]] = [
    (-1, "-1"),  # would read the last cell
    (104, "104"),  # e1 has 104 free cells
    (2.5, "2.5"),  # would be cut to 2
    (2.0, "2.0"),
    (True, "True"),
    ((1, 1, 1), r"\(1, 1, 1\)"),  # a cell, not its index
    ("3", "'3'"),
    (None, "None"),
]


@pytest.mark.parametrize(("cell", "shown"), BAD_CELLS)
def test_q_after_refuses_what_is_not_a_free_cell_index(
    task: Task, cell: object, shown: str
) -> None:
    with pytest.raises(CellError, match=f"cell is {shown}, expected a free-cell index"):
        task.q_after(cell)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("cells", "shown"),
    [
        ([0, -1], "cell index -1 is not"),
        ([0, 104], "cell index 104 is not"),
        (np.array([3, 200]), "cell index 200 is not"),
        ([0, 2.5], "cells has 2.5,"),
        ([0, True], "cells has True,"),
        (np.array([0.0, 1.0]), "cells has"),
        (np.array([True]), "cells has"),
        ([[0, 1], [2]], r"cells has \[0, 1\],"),
        ("01", "cells has '01',"),
    ],
)
def test_run_and_letters_at_refuse_bad_cells(task: Task, cells: object, shown: str) -> None:
    for method in (task.run, task.letters_at):
        with pytest.raises(CellError, match=shown):
            method(cells)  # type: ignore[operator]


@pytest.mark.parametrize("q", [-1, 99, 1.0, True, "0", (0,)])
def test_q_after_run_and_started_at_refuse_a_state_not_of_the_task(task: Task, q: object) -> None:
    calls: list[tuple[str, Callable[[], object]]] = [
        ("q", lambda: task.q_after(0, q)),  # type: ignore[arg-type]
        ("q", lambda: task.run([0], q)),  # type: ignore[arg-type]
        ("state", lambda: task.started_at(q)),  # type: ignore[arg-type]
    ]
    for what, call in calls:
        with pytest.raises(InvalidArgumentError, match=f"{what} is .*expected an automaton state"):
            call()


def test_good_cells_and_states_read_as_before(e1: World, task: Task) -> None:
    cells = [e1.index_of(c) for c in [(1, 1, 1), (2, 1, 1), (3, 1, 1)]]
    full = task.letter_of_cell
    assert np.array_equal(task.letters_at(cells), full[cells])
    assert np.array_equal(task.letters_at(np.array(cells, dtype=np.uint16)), full[cells])
    assert task.letters_at([[cells[0]], [cells[1]]]).shape == (2, 1)
    assert task.letters_at(np.int64(cells[0])) == full[cells[0]]
    assert task.letters_at([]).shape == (0,)
    q = task.q_after(cells[0])
    assert task.q_after(np.int32(cells[0])) == q == int(task.delta[task.q0, full[cells[0]]])
    assert task.q_after(cells[1], np.int64(q)) == int(task.delta[q, full[cells[1]]])
    assert task.run(cells) == task.run(np.array(cells), task.q0) == task.run(tuple(cells))
    assert task.run([], q) == q
    started = task.started_at(np.int64(q))
    assert started.q0 == task.n_states and started.q_after(cells[2]) == q


# -- #6: a Task on another world ------------------------------------------------------------
def test_a_task_on_a_world_with_its_letters_is_a_copy_bound_to_that_world(
    e1: World, task: Task, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    e1.save(tmp_path / "e1.json")
    again = World.load(tmp_path / "e1.json")

    def world_sized(*args: object, **kwargs: object) -> None:
        raise AssertionError("for_world compared the labelling of every cell")

    with monkeypatch.context() as m:
        m.setattr(World, "letters", world_sized)
        m.setattr(Task, "letter_of_cell", property(world_sized))
        bound = apmdp.task(again, task)
        assert apmdp.task(again, task) is bound  # remembered while in use
    assert bound is not task and bound.world is again and task.world is e1
    assert bound.delta is task.delta and bound.letters == task.letters
    assert apmdp.task(e1, task) is task and apmdp.task(e1, bound).world is e1
    for method in ("apmdp", "pmdp"):
        res = apmdp.plan(again, task, method=method)
        assert res.task is bound and res.task.world is again
        assert res.cells == apmdp.plan(e1, task, method=method).cells
        started = apmdp.plan(again, task, start_state=task.q0, method=method)
        assert started.task is bound and started.check is not None and started.check.ok
    # a world with other letters is refused, in O(rooms) too
    with monkeypatch.context() as m:
        m.setattr(World, "letters", world_sized)
        with pytest.raises(InvalidArgumentError, match=r"built for the world 'e1'.*'e2'"):
            apmdp.task(worlds.get("e2"), task)


# -- #10: one way to build a task -------------------------------------------------------------
def test_build_task_has_no_alias_and_the_cli_automaton_is_the_tasks(
    e1: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    from apmdp import ltl
    from apmdp.cli_plan import task_automaton
    from apmdp.plan import task as task_module

    assert not hasattr(task_module, "prepare_task") and "prepare_task" not in task_module.__all__
    text = "F (room_5 & F room_9) & G !room_2"
    f = ltl.parse(text)
    expected = ltl.to_automaton(f, e1.letters(sorted(f.propositions))[0])

    def world_sized(*args: object, **kwargs: object) -> None:
        raise AssertionError("the automaton read the letter of every cell")

    monkeypatch.setattr(World, "letters", world_sized)
    for given in (text, f):
        aut = task_automaton(e1, given)
        assert list(aut.edges()) == list(expected.edges()) and aut.n_letters == expected.n_letters
        assert (aut.initial, aut.accepting, aut.rejecting) == (
            expected.initial,
            expected.accepting,
            expected.rejecting,
        )
    every = task_automaton(None, text)
    assert every.n_letters == 2 ** len(f.propositions)
