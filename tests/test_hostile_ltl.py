"""LTL, HOA and the automaton budget against hostile and careless input (issue 12: 3, 6, 9).

- Every translation has a budget of work (``max_states``) and time (``time_limit``); past
  it the API raises :class:`AutomatonTooLargeError` (its time subclass for the deadline),
  ``plan()`` returns status ``budget``, and ``apmdp plan`` exits 1 with the JSON document.
  No test here depends on speed: a time budget is tested with a deadline that has already
  passed (``time_limit=0``), a work budget with a tiny ``max_states``.
- HOA input: deep nesting, huge integers in every integer position and odd characters
  are one :class:`HOAError` with line and column (never RecursionError or ValueError).
- The LTL parser refuses deep nesting, also through ``xor`` chains; printers and the
  translator handle the deepest formula it accepts.
- Guards are exact (and minimum where it can be checked by brute force), also past the
  search budget.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

import apmdp
from apmdp import ltl
from apmdp.cli import main
from apmdp.errors import (
    AutomatonTimeLimitError,
    AutomatonTooLargeError,
    HOAError,
    InvalidArgumentError,
    ParseError,
)
from apmdp.ltl import boolmin, from_hoa, holds, parse, to_automaton
from apmdp.ltl.budget import Deadline, running, tick
from apmdp.ltl.dfa import minimise
from apmdp.ltl.hoa import MAX_HOA_NESTING
from apmdp.ltl.parser import MAX_DEPTH
from apmdp.plan.result import PlanStatus
from ltl_brute import min_cover_cost

#: A hang guard for the subprocess only: the case ends in a second or two.
GUARD_S = 600

E1 = apmdp.worlds.get("e1")


def cell_visits(n: int) -> str:
    """``F c1 & ... & F cn`` over n cells of E1 spread across the world."""
    cells = [E1.cell_at(i) for i in range(E1.n_cells)]
    step = max(1, len(cells) // n)
    return " & ".join(f"F cell_{x}_{y}_{z}" for x, y, z in cells[::step][:n])


def one_line(err: str, prefix: str, *needles: str) -> str:
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(prefix), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # a usage error
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


# -- the budget: API ---------------------------------------------------------------------
def test_state_budget_raises_with_the_limit_named() -> None:
    letters, _ = E1.letters(sorted(parse(cell_visits(30)).propositions))
    with pytest.raises(AutomatonTooLargeError) as info:
        to_automaton(cell_visits(30), letters, max_states=50)
    assert info.value.limit == "max_states"
    assert not isinstance(info.value, AutomatonTimeLimitError)
    assert "max_states=50" in str(info.value) and "--max-states" in str(info.value)


def test_expired_deadline_raises_the_time_budget() -> None:
    with pytest.raises(AutomatonTimeLimitError) as info:
        to_automaton("F a & F b", time_limit=0)
    assert isinstance(info.value, AutomatonTooLargeError)
    assert info.value.limit == "time_limit"
    assert "time limit of 0 s" in str(info.value) and "--time-limit" in str(info.value)
    assert "F a & F b" in str(info.value)
    assert to_automaton("F a & F b", time_limit=None).n_states == 4


def test_an_outer_deadline_applies_inside_and_cannot_be_extended() -> None:
    past = Deadline(1.0, start=time.monotonic() - 10.0)
    assert past.expired() and past.remaining() < 0
    with running(past), pytest.raises(AutomatonTimeLimitError):
        to_automaton("F a", time_limit=None)
    with running(past), pytest.raises(AutomatonTimeLimitError):
        to_automaton("F a", time_limit=1e6)  # the earlier deadline wins
    to_automaton("F a", time_limit=None)  # the block ended: no deadline any more
    tick()


def test_minimisation_checks_the_deadline() -> None:
    delta = np.arange(8, dtype=np.int64).reshape(8, 1) % 8
    labels = np.zeros(8, dtype=np.int64)
    minimise(delta, labels)
    with running(Deadline(0.0)), pytest.raises(AutomatonTimeLimitError):
        minimise(delta, labels)


def test_guard_search_checks_an_active_deadline() -> None:
    aut = to_automaton("F a & F b")
    with running(Deadline(0.0)), pytest.raises(AutomatonTimeLimitError):
        aut.edges()
    assert len(aut.edges()) == 5  # nothing half-done was kept


def test_the_deadline_is_per_thread() -> None:
    results: list[int] = []

    def other() -> None:
        results.append(to_automaton("F a & F b", time_limit=None).n_states)

    with running(Deadline(0.0)):
        worker = threading.Thread(target=other)
        worker.start()
        worker.join()
    assert results == [4]


@pytest.mark.parametrize("bad", [-1, -0.5, float("nan"), float("inf"), "3", True, None])
def test_bad_time_limits_are_refused(bad: object) -> None:
    if bad is None:
        to_automaton("F a", time_limit=None)  # None: no limit
        return
    with pytest.raises(InvalidArgumentError, match="time_limit"):
        to_automaton("F a", time_limit=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="time_limit"):
        apmdp.plan(E1, "F red_room", time_limit=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [0, -3, 1.5, "10", True])
def test_bad_state_budgets_are_refused(bad: object) -> None:
    with pytest.raises(InvalidArgumentError, match="max_states"):
        to_automaton("F a", max_states=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="max_states"):
        apmdp.plan(E1, "F red_room", max_states=bad)  # type: ignore[arg-type]


def test_plan_returns_status_budget() -> None:
    by_states = apmdp.plan(E1, cell_visits(30), max_states=50)
    assert by_states.status is PlanStatus.BUDGET and not by_states.solved
    assert "max_states=50" in by_states.stats.note
    by_time = apmdp.plan(E1, "F red_room", time_limit=0)
    assert by_time.status is PlanStatus.BUDGET
    assert "time limit" in by_time.stats.note
    assert by_time.cells == [E1.start] and by_time.length is None
    assert apmdp.plan(E1, "F red_room", max_states=3, time_limit=60).solved


# -- the budget: the command line --------------------------------------------------------
def test_cli_budget_by_states_exits_1_with_the_json_document(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run(capsys, "plan", "--ltl", cell_visits(30), "--max-states", "50", "--json")
    assert code == 1
    doc = json.loads(out)
    assert doc["status"] == "budget" and doc["automaton"] is None
    assert doc["length"] is None and doc["actions"] == [] and doc["check"] is False
    assert "max_states=50" in doc["note"] and "--max-states" in doc["note"]
    one_line(err, "apmdp: budget: ", "max_states=50")


def test_cli_budget_by_an_expired_deadline(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "plan", "--ltl", "F red_room", "--time-limit", "0", "--json")
    assert code == 1
    doc = json.loads(out)
    assert doc["status"] == "budget" and doc["automaton"] is None
    assert "time limit of 0 s" in doc["note"] and "--time-limit" in doc["note"]
    one_line(err, "apmdp: budget: ", "--time-limit")
    code, out, err = run(capsys, "plan", "--ltl", "F red_room", "--time-limit", "0")
    assert code == 1
    assert "automaton   not built" in out and "plan        budget: " in out
    one_line(err, "apmdp: budget: ")


def test_cli_budget_in_a_real_process() -> None:
    argv = ["plan", "--ltl", cell_visits(30), "--time-limit", "0", "--json"]
    proc = subprocess.run(
        [sys.executable, "-m", "apmdp.cli", *argv],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=GUARD_S,
    )
    assert proc.returncode == 1
    assert json.loads(proc.stdout)["status"] == "budget"
    one_line(proc.stderr, "apmdp: budget: ", "time limit")


def test_cli_budget_options_are_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys, "plan", "--ltl", "F red_room", "--max-states", "5", "--time-limit", "60.5"
    )
    assert code == 0 and err == "" and "plan        " in out
    code, out, err = run(capsys, "automaton", "F a & F b", "--max-states", "4", "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["status"] == "built" and doc["states"] == 4


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--max-states", "0"),
        ("--max-states", "-3"),
        ("--max-states", "abc"),
        ("--max-states", "1.5"),
        ("--max-states", ""),
        ("--max-states", "9" * 5000),
        ("--time-limit", "-1"),
        ("--time-limit", "nan"),
        ("--time-limit", "inf"),
        ("--time-limit", "1e999"),
        ("--time-limit", "soon"),
        ("--time-limit", "1" * 5000),
    ],
)
@pytest.mark.parametrize("command", [["plan", "--ltl", "F red_room"], ["automaton", "F a"]])
def test_cli_bad_budget_values_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], command: list[str], option: str, value: str
) -> None:
    code, out, err = run(capsys, *command, f"{option}={value}")
    assert code == 2 and out == ""
    line = one_line(err, "apmdp: error: ", option)
    assert len(line) < 400


def test_cli_automaton_budget_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "automaton", "F a & F b & F c", "--max-states", "3")
    assert code == 1 and out == ""
    one_line(err, "apmdp: budget: ", "max_states=3")
    code, out, err = run(capsys, "automaton", "F red_room", "--world", "e1", "--time-limit", "0")
    assert code == 1
    one_line(err, "apmdp: budget: ", "time limit")
    code, out, err = run(capsys, "automaton", "F a & F b", "--time-limit", "0", "--json")
    assert code == 1
    doc = json.loads(out)
    assert doc["status"] == "budget" and "--time-limit" in doc["note"]


# -- HOA: nesting ------------------------------------------------------------------------
def hoa(label: str = "0", acc: str = "1 Inf(0)", extra: str = "") -> str:
    return (
        f'HOA: v1\nStates: 1\nStart: 0\nAP: 1 "a"\n{extra}Acceptance: {acc}\n--BODY--\n'
        f"State: 0 {{0}}\n[{label}] 0\n--END--\n"
    )


A, NONE = frozenset({"a"}), frozenset()


def test_hoa_deeply_parenthesised_label_is_a_hoa_error() -> None:
    with pytest.raises(HOAError) as info:
        from_hoa(hoa("(" * 20_000 + "0" + ")" * 20_000))
    message = str(info.value)
    assert "line 8" in message and f"deeper than {MAX_HOA_NESTING}" in message
    assert info.value.column == MAX_HOA_NESTING + 2
    assert isinstance(info.value, ValueError) and "\n" not in message
    # the deepest accepted nesting reads fine
    text = "(" * MAX_HOA_NESTING + "!0" + ")" * MAX_HOA_NESTING
    assert from_hoa(hoa(text)).accepts([NONE]) and not from_hoa(hoa(text)).accepts([A])


@pytest.mark.parametrize(("count", "positive"), [(20_000, True), (20_001, False)])
def test_hoa_long_negation_runs_are_read(count: int, positive: bool) -> None:
    aut = from_hoa(hoa("!" * count + "0"))
    assert aut.accepts([A]) is positive and aut.accepts([NONE]) is not positive


def test_hoa_long_chains_are_read() -> None:
    assert from_hoa(hoa(" & ".join(["0"] * 20_000))).accepts([A])
    assert from_hoa(hoa(" | ".join(["!0"] * 20_000))).accepts([NONE])
    assert from_hoa(hoa(acc="1 " + " & ".join(["Inf(0)"] * 20_000))).accepts([A])


def test_hoa_deeply_parenthesised_acceptance_is_a_hoa_error() -> None:
    with pytest.raises(
        HOAError, match=f"acceptance condition nested deeper than {MAX_HOA_NESTING}"
    ):
        from_hoa(hoa(acc="1 " + "(" * 20_000 + "Inf(0)" + ")" * 20_000))


def test_hoa_alias_chains_are_evaluated_once_per_node() -> None:
    # each alias uses the previous one three times: a tree of 3^40 nodes, a DAG of 120
    aliases = ["Alias: @a0 0\n"]
    aliases += [f"Alias: @a{i} (@a{i - 1} & !@a{i - 1}) | @a{i - 1}\n" for i in range(1, 41)]
    aut = from_hoa(hoa("@a40", extra="".join(aliases)))
    assert aut.accepts([A]) and not aut.accepts([NONE])
    # and a chain of 20,000 negations through aliases
    aliases = ["Alias: @n0 0\n"] + [f"Alias: @n{i} !@n{i - 1}\n" for i in range(1, 20_001)]
    aut = from_hoa(hoa("@n20000", extra="".join(aliases)))
    assert aut.accepts([A]) and not aut.accepts([NONE])


# -- HOA: integers and characters --------------------------------------------------------
BIG = "9" * 5000


@pytest.mark.parametrize(
    ("where", "text"),
    [
        ("States:", hoa().replace("States: 1", f"States: {BIG}")),
        ("Start:", hoa().replace("Start: 0", f"Start: {BIG}")),
        ("AP:", hoa().replace("AP: 1", f"AP: {BIG}")),
        ("Acceptance: count", hoa(acc=f"{BIG} Inf(0)")),
        ("Inf(set)", hoa(acc=f"1 Inf({BIG})")),
        ("Fin(!set)", hoa(acc=f"1 Fin(!{BIG})")),
        ("State:", hoa().replace("State: 0", f"State: {BIG}")),
        ("edge target", hoa().replace("] 0", f"] {BIG}")),
        ("state mark", hoa().replace("{0}", "{" + BIG + "}")),
        ("edge mark", hoa().replace("] 0", "] 0 {" + BIG + "}")),
        ("label AP", hoa(BIG)),
        ("alias body", hoa("@x", extra=f"Alias: @x {BIG}\n")),
        ("unknown header", hoa(extra=f"tool-extra: {BIG}\n")),
        ("apmdp-letters count", hoa(extra=f'apmdp-letters: {BIG} "0"\n')),
        ("apmdp-letters AP", hoa(extra=f'apmdp-letters: 1 "{BIG}"\n')),
    ],
)
def test_hoa_huge_integers_are_hoa_errors(where: str, text: str) -> None:
    with pytest.raises(HOAError) as info:
        from_hoa(text)
    message = str(info.value)
    assert "line " in message and "col " in message, (where, message)
    assert info.value.column is not None
    assert len(message) < 300 and "\n" not in message


def test_hoa_integer_limits() -> None:
    with pytest.raises(HOAError, match="integer of 11 digits"):
        from_hoa(hoa().replace("States: 1", "States: 12345678901"))
    with pytest.raises(HOAError, match="too large"):
        from_hoa(hoa().replace("States: 1", "States: 2147483648"))


@pytest.mark.parametrize(
    "text",
    [
        hoa().replace("States: 1", "States: ²"),  # a digit to str.isdigit, not to int()
        hoa().replace("States: 1", "States: ١"),  # Arabic-Indic one
        hoa().replace("Start: 0", "Start: 0\né: 1"),  # used to loop forever
        hoa().replace("Start: 0", "Start: 0\nnämе: 1"),
        hoa(extra='apmdp-letters: 1 "²"\n'),
        hoa(extra="Alias: @é 0\n"),
    ],
)
def test_hoa_odd_characters_are_hoa_errors(text: str) -> None:
    with pytest.raises(HOAError) as info:
        from_hoa(text)
    assert "line " in str(info.value)


# -- the LTL parser and printers ---------------------------------------------------------
@pytest.mark.parametrize(
    "text",
    [
        "(" * 20_000 + "a" + ")" * 20_000,
        "!" * 20_000 + "a",
        "X " * 20_000 + "a",
        " U ".join(["a"] * 20_000),
        " -> ".join(["a"] * 20_000),
        " xor ".join(f"p{i % 5}" for i in range(14_000)),  # left-assoc: used to build deep
        " ^ ".join(["a", "b"] * 8_000),
    ],
)
def test_ltl_deep_nesting_is_a_parse_error(text: str) -> None:
    with pytest.raises(ParseError, match=f"nested deeper than {MAX_DEPTH}") as info:
        parse(text)
    assert info.value.column is not None


def _deepest(make: Callable[[int], str]) -> str:
    """The text ``make(n)`` for the largest n the parser accepts."""
    n = 1
    while True:
        try:
            parse(make(n + 1))
        except ParseError:
            return make(n)
        n += 1


def test_ltl_deepest_formulas_print_simplify_and_translate() -> None:
    families: list[Callable[[int], str]] = [
        lambda n: " xor ".join(f"p{i % 3}" for i in range(n)),
        lambda n: "(" * n + " xor ".join(["a", "(b"] * 1) + ")" * (n + 1),
        lambda n: "X " * n + "a",
        lambda n: " U ".join(["a", "b"] * n),
        lambda n: "".join(f"(p{i % 3} {'URWM'[i % 4]} " for i in range(n)) + "a" + ")" * n,
        lambda n: " <-> ".join(f"F p{i % 3}" for i in range(n)),
        lambda n: "".join(f"!(p{i % 2} xor " for i in range(n)) + "a" + ")" * n,
    ]
    deep = [_deepest(make) for make in families]
    for text in deep:
        f = parse(text)
        assert parse(str(f)) is f, text  # what the parser accepts prints as text it accepts
        f.to_unicode()  # linear, also for xor chains (was exponential)
        ltl.formula.describe(ltl.nnf(f))
        ltl.progress(f, frozenset({"a"}))  # any formula: put in NNF first
        try:
            f.to_prism()
        except InvalidArgumentError as exc:  # nested <-> copy their operands
            assert "would have" in str(exc)
        try:
            # No time limit: under load a deep formula may take long, and the test is
            # about the state and term budgets, never the clock.
            aut = to_automaton(f, max_states=500, time_limit=None)
        except AutomatonTooLargeError as exc:
            assert exc.limit in ("max_states", "dnf_terms")
        else:
            for trace in ([frozenset()], [frozenset({"a"}), frozenset({"b"})]):
                assert aut.accepts(trace) == holds(f, trace[:-1], trace[-1:])


def test_cli_deep_formula_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "plan", "--ltl", " xor ".join(["red_room"] * 5000))
    assert code == 2 and out == ""
    one_line(err, "apmdp: error: ", "nested deeper")


# -- guards ------------------------------------------------------------------------------
def _cost(f: ltl.Formula) -> tuple[int, int]:
    if f.op in ("true", "false"):
        return 0, 0
    cubes = f.args if f.op == "|" else (f,)
    return len(cubes), sum(len(c.args) if c.op == "&" else 1 for c in cubes)


def test_guards_are_minimum_on_random_alphabets_of_four_names() -> None:
    rng = np.random.default_rng(12)
    props = ["a", "b", "c", "d"]
    letters = [frozenset(p for i, p in enumerate(props) if v >> i & 1) for v in range(16)]
    for _ in range(40):
        kinds = rng.integers(0, 3, size=16)  # 0 on, 1 off, 2 not a letter (don't care)
        on = {v for v in range(16) if kinds[v] == 0}
        off = {v for v in range(16) if kinds[v] == 1}
        f = boolmin.minimal_dnf(props, [letters[v] for v in on], [letters[v] for v in off])
        assert all(holds(f, [], [letters[v]]) for v in on)
        assert not any(holds(f, [], [letters[v]]) for v in off)
        if on and off:
            assert _cost(f) == min_cover_cost(4, on, off), (str(f), on, off)


def test_guards_stay_exact_past_the_search_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(boolmin, "_PRIME_BUDGET", 0)
    monkeypatch.setattr(boolmin, "_COVER_BUDGET", 0)
    rng = np.random.default_rng(5)
    props = [f"p{i}" for i in range(6)]
    letters = [frozenset(p for i, p in enumerate(props) if v >> i & 1) for v in range(64)]
    for _ in range(40):
        kinds = rng.integers(0, 3, size=64)
        on = [letters[v] for v in range(64) if kinds[v] == 0]
        off = [letters[v] for v in range(64) if kinds[v] == 1]
        f = boolmin.minimal_dnf(props, on, off)
        assert all(holds(f, [], [x]) for x in on)
        assert not any(holds(f, [], [x]) for x in off)


def test_guards_of_the_nine_conjunct_until_task_are_exact_and_small() -> None:
    # the shape that took 48.7 s to print: ten-odd "!x U y" conjuncts over rooms
    text = " & ".join(f"(!room_{i} U room_{i + 9})" for i in range(1, 10))
    f = parse(text)
    letters, _ = E1.letters(sorted(f.propositions))
    aut = to_automaton(f, letters)
    assert aut.n_states == 513
    edges = aut.edges()
    assert len(edges) == 2815
    for q, q2, g in edges:
        for lid in range(aut.n_letters):
            assert holds(g.formula, [], [aut.letters[lid]]) == (aut.delta[q, lid] == q2)
        assert _cost(g.formula)[0] == 1  # rooms are exclusive: one cube suffices here
    loops = 0
    for q in range(aut.n_states):
        loop = aut.self_loop(q)
        if loop is not None:
            loops += 1
            for lid in range(aut.n_letters):
                assert holds(loop.formula, [], [aut.letters[lid]]) == (aut.delta[q, lid] == q)
    assert loops > 500
