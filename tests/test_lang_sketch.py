"""Task sketches: composition by rule, reading formulas back, the coverage grammar."""

from __future__ import annotations

import numpy as np
import pytest

from apmdp import ltl
from apmdp.errors import TranslationError
from apmdp.lang.sketch import (
    GLOBAL_KINDS,
    Item,
    Sketch,
    SketchGrammar,
    from_formula,
    parse_sketch,
    verbalise,
)
from apmdp.lang.tokens import SPECIALS

COMPOSED = [
    ("go a", "F a"),
    ("go a go b go c", "F (a & F (b & F c))"),
    ("go a or b go c", "F ((a | b) & F c)"),
    ("any a any b", "F a & F b"),
    ("any a any b go c", "F (a & F (b & F c)) | F (b & F (a & F c))"),
    ("go x any a any b", "F (x & F a & F b)"),
    ("never a or b go c", "F c & G !a & G !b"),
    ("go c always f", "F c & G f"),
    ("hold a go b", "a U b"),
    ("shun a go b go c", "!a U (b & F c)"),
    ("shun a or b go c", "!(a | b) U c"),
    ("hold f go a settle b", "f U (a & F G b)"),
    ("go a settle b", "F (a & F G b)"),
    ("settle a", "F G a"),
    ("from a go b", "F b"),
    ("never a", "G !a"),
    ("go a go b go a", "F (a & F (b & F a))"),
    # a constraint between the members of an any-order group does not split it
    ("any a never z any b", "F a & F b & G !z"),
]


@pytest.mark.parametrize(("sketch", "expected"), COMPOSED)
def test_composition_by_rule(sketch: str, expected: str) -> None:
    s = parse_sketch(sketch)
    assert ltl.equivalent(s.formula(), ltl.parse(expected))
    assert ltl.parse(s.formula_text()) == s.formula()


def test_composition_prints_the_corpus_token_syntax() -> None:
    assert parse_sketch("go a go b").formula_text() == "F ( a & F ( b ) )"
    assert parse_sketch("shun a go b").formula_text() == "~ ( a ) U ( b )"
    assert parse_sketch("go a never b").formula_text() == "F ( a ) & G ( ~ ( b ) )"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("go", "expected a place"),
        ("go a or", "expected a place"),
        ("walk a", "expected a kind"),
        ("go a settle b go c", "'settle' must be the last step"),
        ("hold a", "must be followed by a go/settle"),
        ("shun a any b any c", "must be followed by a go/settle"),
        ("go a or a", "names a place twice"),
        ("from a", "asks for nothing"),
        ("any a any b any c any d any e any f", "more than 5 places"),
    ],
)
def test_malformed_sketches_are_refused(text: str, message: str) -> None:
    with pytest.raises(TranslationError, match=message):
        parse_sketch(text)


def random_sketch(rng: np.random.Generator, places: list[str]) -> Sketch:
    """A random well-formed sketch over distinct places (for the properties below)."""
    pool = list(rng.permutation(places))

    def take(k: int) -> tuple[str, ...]:
        out = tuple(pool[:k])
        del pool[:k]
        return out

    items: list[Item] = []
    n_steps = int(rng.integers(0, 4))
    for k in range(n_steps):
        last = k == n_steps - 1
        kind = str(rng.choice(["go", "go", "any", "hold", "shun", "settle"]))
        if kind in ("hold", "shun") and last:
            kind = "go"
        if kind == "settle" and not last:
            kind = "go"
        if len(pool) < 3:
            break
        if kind == "any":
            for _ in range(int(rng.integers(2, 4))):
                if pool:
                    items.append(Item("any", take(1)))
            continue
        items.append(Item(kind, take(int(rng.integers(1, 3)))))
        if kind in ("hold", "shun") and pool:
            items.append(Item("go", take(1)))
    for kind in GLOBAL_KINDS[:2]:
        if pool and rng.random() < 0.4:
            items.append(Item(kind, take(int(rng.integers(1, 3)))))
    if not items:
        items.append(Item("go", take(1)))
    # an any-order group must not end right before a hold/shun's target: re-parse checks it
    return parse_sketch(" ".join(Sketch(tuple(items)).tokens()))


def test_composed_formulas_read_back_to_an_equivalent_sketch() -> None:
    rng = np.random.default_rng(5)
    places = [f"p{k}" for k in range(9)]
    seen = 0
    for _ in range(300):
        try:
            s = random_sketch(rng, places)
        except TranslationError:
            continue
        back = from_formula(s.formula())
        assert back is not None, str(s)
        assert ltl.equivalent(back.formula(), s.formula()), (str(s), str(back))
        assert verbalise(back)
        seen += 1
    assert seen > 200


def test_formulas_outside_the_fragment_do_not_read_back() -> None:
    for text in ["G F a", "X a", "a R b", "F a & F (b & F c)", "F (a & b)", "a -> F b"]:
        assert from_formula(ltl.parse(text)) is None, text


def test_verbalise() -> None:
    s = parse_sketch("go red_room go blue_room go landmark_3 never green_room")
    assert verbalise(s) == (
        "go to red_room, then go to blue_room, then go to landmark_3; never enter green_room"
    )
    s = parse_sketch("shun a go b any c any d always f")
    assert verbalise(s) == (
        "avoid a until you reach b, then visit c and d in any order; stay in f the whole time"
    )


def test_substitute_grounds_placeholders() -> None:
    s = parse_sketch("go #1 never #0")
    assert str(s.substitute(["red_room", "landmark_1"])) == "go landmark_1 never red_room"
    with pytest.raises(TranslationError, match="only 1 places"):
        s.substitute(["red_room"])


VOCAB = [*SPECIALS, "go", "any", "settle", "hold", "shun", "never", "always", "from", "or"] + [
    f"#{k}" for k in range(8)
]


@pytest.mark.parametrize("seed", range(40))
def test_grammar_walks_end_in_sketches_that_use_every_referent(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grammar = SketchGrammar(VOCAB)
    n_refs = int(rng.integers(1, 7))
    refs = {f"#{k}" for k in range(n_refs)}
    state = grammar.start()
    out: list[str] = []
    limit = 40
    for t in range(limit):
        allowed = grammar.allowed(state, limit - t, refs)
        assert allowed, (out, state)
        tok = int(rng.choice(allowed))
        state = grammar.step(state, tok)
        if tok == grammar.eos:
            break
        out.append(VOCAB[tok])
    assert state.done, out
    sketch = parse_sketch(out)
    assert set(sketch.places) == refs
    sketch.formula_text()


def test_grammar_counts_an_any_order_group_across_constraints() -> None:
    grammar = SketchGrammar(VOCAB)
    refs = {f"#{k}" for k in range(7)}
    state = grammar.start()
    any_id = VOCAB.index("any")
    # five members with a constraint between them: a sixth member is not allowed
    for tok in ["any", "#0", "any", "#1", "never", "#6", "any", "#2", "any", "#3", "any", "#4"]:
        state = grammar.step(state, VOCAB.index(tok))
    assert any_id not in grammar.allowed(state, 30, refs)
    assert VOCAB.index("go") in grammar.allowed(state, 30, refs)
