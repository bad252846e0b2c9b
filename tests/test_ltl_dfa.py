"""The list and numpy versions of the table operations give the same automata."""

from __future__ import annotations

import numpy as np
import pytest

from apmdp.ltl import automaton, dfa, parse, to_automaton
from apmdp.ltl.translate import Monitor


def random_monitor(rng: np.random.Generator, m: int, k: int) -> Monitor:
    delta = rng.integers(0, m, size=(m, k)).astype(np.int64)
    stay = rng.random((m, k)) < rng.random()
    return Monitor(delta, stay, int(rng.integers(m)))


def tables(monitor: Monitor) -> tuple[Monitor, automaton._Table]:
    mon = automaton._minimal_monitor(monitor)
    return mon, automaton._planning_table(mon)


@pytest.mark.parametrize("seed", range(40))
def test_list_and_numpy_tables_agree(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    monitor = random_monitor(rng, int(rng.integers(1, 30)), int(rng.integers(1, 6)))
    mon_rows, table_rows = tables(monitor)
    monkeypatch.setattr(dfa, "SMALL_TABLE", 0)  # every table is "large": numpy
    mon_np, table_np = tables(monitor)
    assert np.array_equal(mon_rows.delta, mon_np.delta)
    assert np.array_equal(mon_rows.stay, mon_np.stay)
    assert mon_rows.initial == mon_np.initial == 0
    assert np.array_equal(table_rows[0], table_np[0])
    assert table_rows[1:] == table_np[1:]
    raw = automaton._planning_table(monitor)  # the planning table is canonical
    assert np.array_equal(raw[0], table_np[0]) and raw[1:] == table_np[1:]


@pytest.mark.parametrize("text", ["F a & F b & G !c", "!a U b", "F (a & X (b R c))", "a W G b"])
def test_list_and_numpy_automata_agree(text: str, monkeypatch: pytest.MonkeyPatch) -> None:
    small = to_automaton(parse(text))
    monkeypatch.setattr(dfa, "SMALL_TABLE", 0)
    large = to_automaton(parse(text))
    assert np.array_equal(small.delta, large.delta)
    assert (small.initial, small.accepting, small.rejecting) == (
        large.initial,
        large.accepting,
        large.rejecting,
    )
    assert small._monitor.residuals == large._monitor.residuals


def test_list_versions_check_the_deadline() -> None:
    from apmdp.errors import AutomatonTimeLimitError
    from apmdp.ltl.budget import Deadline, running

    rows = [[(q + 1) % 8] for q in range(8)]
    assert dfa.minimise_rows(rows, [0] * 8) == [0] * 8
    for call in (
        lambda: dfa.minimise_rows(rows, [0] * 8),
        lambda: dfa.renumber_rows(rows, 0),
        lambda: dfa.can_reach_rows(rows, [True] + [False] * 7),
    ):
        with running(Deadline(0.0)), pytest.raises(AutomatonTimeLimitError):
            call()
