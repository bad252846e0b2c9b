"""Planning automata: structure, semantics, guards, limits, equivalence, refusals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from apmdp.errors import (
    AlphabetError,
    AutomatonTooLargeError,
    InvalidArgumentError,
    UnsupportedTaskError,
)
from apmdp.ltl import equivalent, holds, parse, to_automaton
from apmdp.ltl.alphabet import full_alphabet
from apmdp.ltl.boolmin import minimal_dnf
from apmdp.ltl.generate import random_formula
from ltl_brute import min_cover_cost

E: frozenset[str] = frozenset()


def lt(*names: str) -> frozenset[str]:
    return frozenset(names)


@pytest.mark.parametrize(
    ("text", "n_states", "has_rejecting"),
    [
        ("F a", 2, False),
        ("F (a & F b)", 3, False),
        ("F (a & F (b & F c))", 4, False),
        ("F a & F b", 4, False),
        ("!a U b", 3, True),
        ("F a & G b", 3, True),
        ("true", 2, False),
        ("G F a", 2, False),
    ],
)
def test_paper_templates(text: str, n_states: int, has_rejecting: bool) -> None:
    aut = to_automaton(text)
    assert aut.n_states == n_states
    assert (aut.rejecting is not None) == has_rejecting
    assert aut.initial == 0
    assert np.all(aut.delta[aut.accepting] == aut.accepting)
    if aut.rejecting is not None:
        assert np.all(aut.delta[aut.rejecting] == aut.rejecting)
    assert aut.delta.dtype == np.int32 and aut.delta.flags.c_contiguous
    assert not aut.delta.flags.writeable
    assert aut.propositions == tuple(sorted(parse(text).propositions))


def test_false_task_starts_rejected() -> None:
    aut = to_automaton("a & !a | false")
    assert aut.rejecting == aut.initial
    assert not aut.completes([E])


def test_initial_state_is_before_the_first_letter() -> None:
    aut = to_automaton("F a")
    assert aut.initial != aut.accepting
    assert aut.step(aut.initial, {"a"}) == aut.accepting
    assert aut.step(aut.initial, set()) == aut.initial


def test_stutter_semantics_versus_completion() -> None:
    aut = to_automaton("F a & G !b")
    trace = [lt("a"), lt("b")]
    assert aut.completes(trace)  # done at the first letter: a planner stops there
    assert not aut.accepts(trace)  # but a b b b ... violates G !b
    assert aut.accepts([lt("a")])
    g = to_automaton("F a & G b")
    assert g.accepts([lt("b"), lt("a", "b")])
    assert not g.accepts([lt("a")])
    assert g.run([lt("b"), lt("a", "b")])[-1] == g.accepting


def test_recurrence_reads_as_end_where_it_holds() -> None:
    aut = to_automaton("G F a")
    assert aut.accepts([E, lt("a")])
    assert not aut.accepts([lt("a"), E])
    with pytest.raises(UnsupportedTaskError, match=r"recurrence.*F a"):
        aut.require_supported()


@pytest.mark.parametrize(
    "text", ["G F a", "G (a -> F b)", "G F a & G F b", "G (a U b)", "(F a) W b"]
)
def test_recurrence_refused(text: str) -> None:
    aut = to_automaton(text)
    assert aut.unsupported_reason is not None
    with pytest.raises(UnsupportedTaskError):
        aut.require_supported()


@pytest.mark.parametrize(
    "text", ["F a", "F a & G b", "!a U b", "F G a", "F (a & G b)", "G (a -> X b)", "a W F b"]
)
def test_finite_tasks_supported(text: str) -> None:
    to_automaton(text).require_supported()


def test_alphabet_projection_and_exclusive_guards() -> None:
    rooms = [lt("red_room", "first_floor"), lt("blue_room", "first_floor"), lt("second_floor")]
    aut = to_automaton("F (red_room & F blue_room)", rooms)
    assert aut.letters == tuple(rooms)
    assert aut.n_states == 3
    assert aut.letter_id({"red_room", "first_floor", "zzz"}) == 0
    assert aut.letter_id({"red_room"}) == 0  # projected onto the formula's propositions
    q1 = aut.step(aut.initial, {"red_room", "first_floor"})
    g = aut.guard(aut.initial, q1)
    assert g.letters == frozenset({0})
    assert str(g) == "red_room"  # no '& !blue_room': the two never hold together
    assert str(aut.guard(q1, aut.accepting)) == "blue_room"
    with pytest.raises(AlphabetError, match=r"\{blue_room, red_room\}"):
        aut.step(0, {"red_room", "blue_room"})
    with pytest.raises(AlphabetError, match=r"not in 0\.\.2"):
        aut.step(7, {"red_room"})
    with pytest.raises(AlphabetError, match="empty trace"):
        aut.accepts([])


@pytest.mark.parametrize(
    "alphabet",
    [[], [lt("a"), lt("a")], ["ab"], [lt("a"), 3], "abc"],
)
def test_bad_alphabets(alphabet: object) -> None:
    with pytest.raises(AlphabetError):
        to_automaton("F a", alphabet)  # type: ignore[arg-type]


def test_bad_options() -> None:
    with pytest.raises(InvalidArgumentError, match="unknown backend 'x'"):
        to_automaton("F a", backend="x")
    with pytest.raises(InvalidArgumentError, match="max_states"):
        to_automaton("F a", max_states=0)
    with pytest.raises(AlphabetError, match="2\\^13"):
        to_automaton(" & ".join(f"F p{i}" for i in range(13)))


def test_state_limit() -> None:
    text = " & ".join(f"F p{i}" for i in range(6))
    assert to_automaton(text).n_states == 64
    with pytest.raises(AutomatonTooLargeError, match="max_states=10"):
        to_automaton(text, max_states=10)


def test_guards_partition_every_row() -> None:
    aut = to_automaton("(a U b) & F c & G !d")
    for q in range(aut.n_states):
        ids: set[int] = set()
        loop = aut.self_loop(q)
        if loop is not None:
            ids |= loop.letters
        for q1, q2, g in aut.edges():
            if q1 == q:
                assert q2 != q
                assert not ids & g.letters
                ids |= g.letters
                for lid in g.letters:
                    assert aut.delta[q, lid] == q2
        assert ids == set(range(aut.n_letters))
    assert aut.self_loop(aut.accepting) is not None
    assert str(aut.self_loop(aut.accepting)) == "true"


def _distinguishable(aut: object, p: int, q: int) -> bool:
    delta = aut.delta  # type: ignore[attr-defined]
    acc = aut.accepting  # type: ignore[attr-defined]
    seen = {(p, q)}
    stack = [(p, q)]
    while stack:
        x, y = stack.pop()
        if (x == acc) != (y == acc):
            return True
        for pair in zip(delta[x].tolist(), delta[y].tolist(), strict=True):
            if pair not in seen:
                seen.add(pair)
                stack.append(pair)
    return False


def test_random_formulas_against_the_lasso_evaluator() -> None:
    rng = np.random.default_rng(7)
    props = ["a", "b", "c"]
    letters = full_alphabet(props)
    for _ in range(300):
        f = random_formula(props, depth=4, rng=rng)
        aut = to_automaton(f, letters)
        # Minimal: every two states are distinguished by some trace.
        for p, q in itertools.combinations(range(aut.n_states), 2):
            assert _distinguishable(aut, p, q), (str(f), p, q)
        assert sum(aut.rejecting == q for q in range(aut.n_states)) <= 1
        for _ in range(6):
            n = int(rng.integers(1, 6))
            trace = [letters[int(rng.integers(len(letters)))] for _ in range(n)]
            assert aut.accepts(trace) == holds(f, trace[:-1], trace[-1:]), (str(f), trace)
            done = any(holds(f, trace[:j], [trace[j]]) for j in range(n))
            assert aut.completes(trace) == done, (str(f), trace)


@pytest.mark.parametrize(
    ("f", "g", "same"),
    [
        ("!(a U b)", "!a R !b", True),
        ("a W b", "(a U b) | G a", True),
        ("a M b", "b U (a & b)", True),
        ("a -> b", "!a | b", True),
        ("F a", "G F a", False),
        ("F (a & F b)", "F a & F b", False),
        ("X a", "a", False),
        ("F G a", "G F a", True),  # on stutter-extended words both mean 'end in a'
        ("G a", "a & X G a", True),
    ],
)
def test_equivalent(f: str, g: str, same: bool) -> None:
    assert equivalent(f, g) is same
    assert equivalent(g, f) is same


def test_equivalent_options() -> None:
    assert not equivalent("F a", "G F a")
    assert equivalent("F a", "G F a", semantics="planning")
    # The corpus' 'F (x & !y)' means 'F x' in a world where x and y never hold together.
    world = [E, lt("x"), lt("y")]
    assert equivalent("F (x & !y)", "F x", world)
    assert not equivalent("F (x & !y)", "F x")
    with pytest.raises(InvalidArgumentError):
        equivalent("a", "a & b", semantics="nope")


def test_minimal_dnf_is_minimum() -> None:
    rng = np.random.default_rng(3)
    props = ["a", "b", "c"]
    letters = full_alphabet(props)
    for _ in range(60):
        kinds = rng.integers(0, 3, size=8)  # 0 on, 1 off, 2 not in the alphabet
        on = {i for i in range(8) if kinds[i] == 0}
        off = {i for i in range(8) if kinds[i] == 1}
        f = minimal_dnf(props, [letters[i] for i in on], [letters[i] for i in off])
        for i in on:
            assert holds(f, [], [letters[i]])
        for i in off:
            assert not holds(f, [], [letters[i]])
        n_cubes = 0 if f.op == "false" else (len(f.args) if f.op == "|" else 1)
        lits = sum(1 for s in f.subformulas() if s.op == "ap")
        k, cost = min_cover_cost(len(props), on, off)
        assert n_cubes == k, (str(f), on, off)
        if f.op != "|" or len({str(x) for x in f.args}) == len(f.args):
            assert lits <= cost or f.op in ("true", "false")


def test_pathological_inputs_fail_cleanly() -> None:
    from apmdp.ltl import parse

    chain = "".join(f"(p{i} <-> " for i in range(40)) + "q" + ")" * 40
    f = parse(chain)
    with pytest.raises(InvalidArgumentError, match="would have"):
        f.to_prism()  # <-> copies its operands: 2^40 characters
    assert str(f).count("<->") == 40  # Spot syntax keeps <->: linear
    aut = to_automaton(f, [E, lt("p0"), lt("q"), lt("p0", "q")])
    assert aut.accepts([lt("p0")]) == holds(f, [], [lt("p0")])
    assert "recurrence" not in (aut.unsupported_reason or "")
    temporal = "".join(f"(F p{i} xor " for i in range(12)) + "q" + ")" * 12
    with pytest.raises(AutomatonTooLargeError, match="disjuncts"):
        to_automaton(temporal, [E, lt("p0"), lt("q")])
