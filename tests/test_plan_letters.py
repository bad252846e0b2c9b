"""A task's labelling read a few cells at a time: no world-sized array unless asked."""

from __future__ import annotations

import gc
import weakref
from collections import OrderedDict

import numpy as np
import pytest

import apmdp
from apmdp import worlds
from apmdp.plan import context as context_module
from apmdp.plan import letters as letters_module
from apmdp.plan import task as task_module
from apmdp.plan.context import PlanningContext
from apmdp.plan.letters import CellLetters

TASKS = [
    "F (room_3 & F cell_5_5_1)",
    "!room_8 U floor_3",
    "F (floor_2 & F (room_30 & F cell_12_2_7))",
    "!room_4 U (room_20 & F floor_1)",
]


def _large(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every world 'large': labellings are read from the layout, never kept."""
    monkeypatch.setattr(letters_module, "KEPT_CELLS", 0)
    monkeypatch.setattr(task_module, "KEPT_CELLS", 0)


@pytest.mark.parametrize("formula", TASKS)
def test_letters_at_reads_the_labelling(monkeypatch: pytest.MonkeyPatch, formula: str) -> None:
    w = worlds.get("e2")
    full = np.asarray(w.letters(sorted(apmdp.ltl.parse(formula).propositions))[1])
    cells = np.random.default_rng(5).integers(w.n_cells, size=200)
    small = apmdp.task(w, formula)
    assert np.array_equal(small.letter_of_cell, full)
    assert np.array_equal(small.letters_at(cells), full[cells])
    _large(monkeypatch)
    big = apmdp.task(w, formula)
    assert np.array_equal(big.letters_at(cells), full[cells])
    assert big._letter_of_cell is None  # nothing world-sized built for the letters
    assert big.q_after(int(cells[0])) == small.q_after(int(cells[0]))
    assert big.run(cells.tolist()) == small.run(cells.tolist())
    assert np.array_equal(big.letter_of_cell, full) and big._letter_of_cell is None
    lab = CellLetters.of_world(w, big.propositions)
    assert lab.kept_bytes == 0 and np.array_equal(lab.at(cells), full[cells])
    assert [lab.of(int(c)) for c in cells[:20]] == full[cells[:20]].tolist()


def test_plans_alike_when_the_labelling_is_read_from_the_layout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    w = worlds.get("e2")
    before = [apmdp.plan(w, t) for t in TASKS]
    _large(monkeypatch)
    monkeypatch.setattr(context_module, "_contexts", OrderedDict())  # a fresh context
    for name, ref in zip(TASKS, before, strict=True):
        got = apmdp.plan(w, name)
        assert got.cells == ref.cells and got.stats.backups == ref.stats.backups
        assert got.task is not None and got.task._letter_of_cell is None


def test_cached_labellings_keep_no_array_on_large_worlds(monkeypatch: pytest.MonkeyPatch) -> None:
    _large(monkeypatch)
    w = worlds.grid(3, 3, 2, 4)
    ctx = PlanningContext(w)
    refs = []
    for room in (3, 5, 7, 9):
        props = (f"room_{room}", f"room_{room + 1}")
        refs.append(weakref.ref(w.letters(props)[1]))
        lab = ctx.cell_letters(props)
        assert ctx.letter_blocks(lab, len(w.letter_layout(props).letters)) is not None
        assert ctx.cell_letters(props) is lab and lab.kept_bytes == 0
    assert ctx.cached_labellings == 4
    w._labelling._letters.clear()  # the world's own cache (a cache: safe to empty)
    gc.collect()
    assert all(r() is None for r in refs)  # only the world's own cache held them


def test_explicit_labelling_arrays_are_held_weakly() -> None:
    w = worlds.get("e1")
    ctx = context_module.PlanningContext(w)
    lab = np.array(w.letters(["room_3"])[1])
    guard = ctx.guard(np.array([True, False]), lab)
    assert np.array_equal(guard.mask, lab == 0)
    ref = weakref.ref(lab)
    del lab, guard
    gc.collect()
    assert ref() is None
