"""Property tests: printer round trips, and fuzzed parser input only raises ParseError."""

from __future__ import annotations

from collections.abc import Callable

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from apmdp.errors import ParseError  # noqa: E402
from apmdp.ltl import FALSE, TRUE, Formula, holds, parse, prop  # noqa: E402
from apmdp.ltl.formula import BINARY as BINARY_OPS  # noqa: E402
from apmdp.ltl.formula import UNARY as UNARY_OPS  # noqa: E402

NAMES = st.sampled_from(["a", "b", "c", "red_room", "landmark_1", "x y", "X", "true_"])
LEAVES = st.one_of(NAMES.map(prop), st.just(TRUE), st.just(FALSE))
UNARY: list[Callable[[Formula], Formula]] = list(UNARY_OPS.values())
BINARY: list[Callable[[Formula, Formula], Formula]] = list(BINARY_OPS.values())


def _extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
    return st.one_of(
        st.tuples(st.sampled_from(UNARY), children).map(lambda t: t[0](t[1])),
        st.tuples(st.sampled_from(BINARY), children, children).map(lambda t: t[0](t[1], t[2])),
    )


FORMULAS = st.recursive(LEAVES, _extend, max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(FORMULAS)
def test_spot_printer_round_trips(f: Formula) -> None:
    text = str(f)
    assert parse(text) is f
    assert parse(f" {text} ") is f


@settings(max_examples=200, deadline=None)
@given(FORMULAS)
def test_prism_and_unicode_printers(f: Formula) -> None:
    p = f.to_prism()
    depth = 0
    for ch in p:
        depth += {"(": 1, ")": -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0
    for op in ("R", "W", "M", "<->", "->", "xor"):
        assert f" {op} " not in p
    assert f.to_unicode()


# Raw syntax trees (no simplification) and a naive evaluator, independent of apmdp.ltl.
RAW_LEAVES = st.one_of(st.sampled_from(["a", "b", "c"]), st.sampled_from(["true", "false"]))
RAW_UNARY = ["!", "X", "F", "G"]
RAW_BINARY = ["&", "|", "->", "<->", "xor", "U", "R", "W", "M"]


def _raw_extend(children: st.SearchStrategy[object]) -> st.SearchStrategy[object]:
    return st.one_of(
        st.tuples(st.sampled_from(RAW_UNARY), children),
        st.tuples(st.sampled_from(RAW_BINARY), children, children),
    )


RAW = st.recursive(RAW_LEAVES, _raw_extend, max_leaves=8)


def raw_text(t: object) -> str:
    if isinstance(t, str):
        return t
    assert isinstance(t, tuple)
    if len(t) == 2:
        return f"{t[0]} ({raw_text(t[1])})"
    return f"({raw_text(t[1])}) {t[0]} ({raw_text(t[2])})"


def naive(t: object, word: list[frozenset[str]], start: int, i: int) -> bool:
    """Truth of raw tree t at position i of word[:start] word[start:]^omega."""
    n = len(word)

    def pos(k: int) -> int:
        return k if k < n else start + (k - start) % (n - start)

    def ev(s: object, k: int) -> bool:
        return naive(s, word, start, pos(k))

    horizon = range(i, i + n + 1)  # every suffix of the lasso occurs within n steps
    if isinstance(t, str):
        return t == "true" or (t != "false" and t in word[i])
    assert isinstance(t, tuple)
    op = t[0]
    if op == "!":
        return not ev(t[1], i)
    if op == "X":
        return ev(t[1], i + 1)
    if op == "F":
        return any(ev(t[1], k) for k in horizon)
    if op == "G":
        return all(ev(t[1], k) for k in horizon)
    x, y = t[1], t[2]
    if op == "&":
        return ev(x, i) and ev(y, i)
    if op == "|":
        return ev(x, i) or ev(y, i)
    if op == "->":
        return (not ev(x, i)) or ev(y, i)
    if op == "<->":
        return ev(x, i) == ev(y, i)
    if op == "xor":
        return ev(x, i) != ev(y, i)
    until = any(ev(y, k) and all(ev(x, j) for j in range(i, k)) for k in horizon)
    always_x = all(ev(x, k) for k in horizon)
    if op == "U":
        return until
    if op == "W":
        return until or always_x
    if op == "M":  # y U (x & y)
        return any(ev(x, k) and ev(y, k) and all(ev(y, j) for j in range(i, k)) for k in horizon)
    if op == "R":  # !(!x U !y)
        return not any((not ev(y, k)) and all(not ev(x, j) for j in range(i, k)) for k in horizon)
    raise AssertionError(op)


WORD_LETTERS = st.frozensets(st.sampled_from(["a", "b", "c"]))


@settings(max_examples=300, deadline=None)
@given(RAW, st.lists(WORD_LETTERS, max_size=5), st.lists(WORD_LETTERS, min_size=1, max_size=5))
def test_parsed_and_simplified_formula_keeps_meaning(
    tree: object, prefix: list[frozenset[str]], loop: list[frozenset[str]]
) -> None:
    f = parse(raw_text(tree))
    word = prefix + loop
    assert holds(f, prefix, loop) == naive(tree, word, len(prefix), 0)


SYMBOLS = list('()!~&|^"abcFGXURWM01 _-<>=[]/\\\t\n$')
WORDS = ["->", "<->", "xor", "true", "false", "&&", "||", "red_room", "~blue_room"]
TOKENS = st.sampled_from([*SYMBOLS, *WORDS])


@settings(max_examples=500, deadline=None)
@given(st.lists(TOKENS, max_size=25).map("".join))
def test_fuzzed_token_soup_only_raises_parse_error(text: str) -> None:
    try:
        f = parse(text)
    except ParseError as exc:
        assert exc.column is None or 1 <= exc.column <= len(text) + 1
        return
    assert parse(str(f)) is f


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=40))
def test_fuzzed_text_only_raises_parse_error(text: str) -> None:
    try:
        f = parse(text)
    except ParseError:
        return
    assert isinstance(f, Formula)
