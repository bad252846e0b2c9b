"""The recursive sketch grammar: determinism, lifting, well-formed sketches, coverage."""

from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest

from apmdp.lang.lifting import CORPUS_PROPOSITIONS, Lexicon
from apmdp.lang.sketch import GLOBAL_KINDS, KINDS, STEP_KINDS, Sketch, parse_sketch, verbalise
from apmdp.lang.synthetic import generate, generate_sketches
from apmdp.ltl import parse

LEX = Lexicon()
PAIRS = generate_sketches(4000, seed=3)
SKETCHES = [parse_sketch(p.formula) for p in PAIRS]


def _groups(sketch: Sketch) -> list[tuple[str, list[tuple[str, ...]]]]:
    return sketch.steps()


def test_same_seed_same_pairs_other_seed_other_pairs() -> None:
    a = generate_sketches(300, seed=11)
    assert a == generate_sketches(300, seed=11)
    assert a == generate_sketches(300, seed=np.random.default_rng(11))
    b = generate_sketches(300, seed=12)
    assert sum(x != y for x, y in zip(a, b, strict=True)) > 250
    # a prefix of a longer draw is the shorter draw
    assert generate_sketches(50, seed=11) == a[:50]


def test_every_place_lifts_and_nothing_else_does() -> None:
    for pair, sketch in zip(PAIRS, SKETCHES, strict=True):
        lifted = LEX.lift(pair.sentence)
        assert set(lifted.referents) == set(sketch.places), (pair, lifted.text)


def test_sketches_are_well_formed_and_compose() -> None:
    for pair, sketch in zip(PAIRS, SKETCHES, strict=True):
        assert str(sketch) == pair.formula
        steps = [it for it in sketch.items if it.kind in STEP_KINDS]
        assert steps, pair
        # a place avoided for the whole task is never also a goal or a place held
        avoided = {a for it in sketch.items if it.kind == "never" for a in it.atoms}
        others = {a for it in sketch.items if it.kind != "never" for a in it.atoms}
        assert not avoided & others, pair
        # one invariant and one origin at most
        kinds = Counter(it.kind for it in sketch.items)
        assert kinds["always"] <= 1 and kinds["from"] <= 1, pair
        # the formula the sketch composes to parses
        parse(sketch.formula_text())


def test_sentences_are_clean() -> None:
    for pair in PAIRS:
        s = pair.sentence
        assert s and s == s.strip() and "  " not in s, pair
        assert "\x01" not in s and "\x02" not in s and "{" not in s, pair


def test_distribution_covers_every_kind_and_size() -> None:
    n = len(SKETCHES)
    kinds = Counter(it.kind for s in SKETCHES for it in s.items)
    assert set(kinds) == set(KINDS)
    for kind in KINDS:
        assert kinds[kind] >= 0.02 * n, (kind, kinds)
    places = Counter(len(s.places) for s in SKETCHES)
    for k in range(1, 7):
        assert places[k] >= 0.07 * n, places
    assert max(places) == 6
    steps = Counter(len(_groups(s)) for s in SKETCHES)
    assert all(steps[k] > 0 for k in range(1, 6)), steps
    groups = Counter(len(m) for s in SKETCHES for kind, m in _groups(s) if kind == "any")
    assert groups[2] and groups[3] and groups[4], groups
    choices = Counter(len(it.atoms) for s in SKETCHES for it in s.items if it.kind == "go")
    assert choices[2] >= 0.02 * n and choices[3] > 0, choices
    nevers = Counter(sum(len(it.atoms) for it in s.items if it.kind == "never") for s in SKETCHES)
    assert nevers[1] and nevers[2] and nevers[3], nevers


def test_combinations_and_positions() -> None:
    def where(sketch: Sketch, kind: str) -> set[str]:
        """Whether a global item stands before, between or after the steps."""
        out = set()
        idx = [i for i, it in enumerate(sketch.items) if it.kind in STEP_KINDS]
        for i, it in enumerate(sketch.items):
            if it.kind == kind:
                out.add("first" if i < idx[0] else "last" if i > idx[-1] else "between")
        return out

    for kind in GLOBAL_KINDS:
        seen = set().union(*(where(s, kind) for s in SKETCHES))
        assert {"first", "last"} <= seen, (kind, seen)
    assert any("between" in where(s, "never") for s in SKETCHES)
    texts = [p.formula for p in PAIRS]
    # hold/shun followed by go and by settle, after earlier steps too
    for kind in ("hold", "shun"):
        followers = Counter(
            s.items[i + 1].kind
            for s in SKETCHES
            for i, it in enumerate(s.items[:-1])
            if it.kind == kind
        )
        assert set(followers) <= {"go", "settle", "never", "always", "from"}
        assert followers["go"] and followers["settle"], followers
        assert any(t.split(" ", 1)[0] == "go" and f" {kind} " in t for t in texts)
    # a place revisited; several never items; never + always + from in one sketch
    assert any(len(s.places) < sum(len(it.atoms) for it in s.items) for s in SKETCHES)
    assert any(sum(it.kind == "never" for it in s.items) >= 2 for s in SKETCHES)
    assert any({"never", "always", "from"} <= {it.kind for it in s.items} for s in SKETCHES)
    # an any-order group next to a sequence step, and a settle at the end of a sequence
    assert any(" any " in t and t.startswith("go ") for t in texts)
    assert any(len(_groups(s)) >= 3 and _groups(s)[-1][0] == "settle" for s in SKETCHES)


def test_the_five_first_grammar_shapes_map_to_sketches() -> None:
    shapes = Counter()
    for s in SKETCHES:
        kinds = " ".join(it.kind for it in s.items)
        if len(s.places) == 2:
            shapes[kinds] += 1
    for kinds in ("go go", "shun go", "go never", "never go", "go always", "always go"):
        assert shapes[kinds] > 0, shapes
    assert any(p.formula.count(" ") == 1 and p.formula.startswith("go ") for p in PAIRS)


def test_other_worlds_names_lift() -> None:
    props = ["kitchen", "room_3", "dining_hall", "floor_2", "garage", "floor_1"]
    lex = Lexicon(props)
    for pair in generate_sketches(1500, seed=5, propositions=props):
        sketch = parse_sketch(pair.formula)
        assert set(sketch.places) <= set(props)
        assert set(lex.lift(pair.sentence).referents) == set(sketch.places), pair


def test_few_propositions() -> None:
    for pair in generate_sketches(200, seed=1, propositions=["red_room", "blue_room"]):
        assert len(parse_sketch(pair.formula).places) <= 2
    assert {p.formula for p in generate_sketches(20, propositions=["kitchen"])} <= {
        "go kitchen",
        "settle kitchen",
    }
    with pytest.raises(ValueError):
        generate_sketches(1, propositions=[])


def test_first_grammar_still_generates_formulas() -> None:
    pairs = generate(50, seed=2)
    assert len(pairs) == 50 and all(" ( " in p.formula for p in pairs)


def test_every_phrase_names_its_places() -> None:
    """Each template mentions the places of its role (a slot left out drops a place)."""
    from apmdp.lang import phrases as ph

    needs: dict[str, tuple[tuple[str, ...], ...]] = {
        "SETTLE_IMP": (("{X}",),),
        "SETTLE_NP": (("{X}",),),
        "ANY_IMP": (("{L}", "{L2}"),),
        "ANY_GER": (("{L}", "{L2}"),),
        "ANY_PERF": (("{L}", "{L2}"),),
        "ANY_NP": (("{L}", "{L2}"),),
        "HOLD_MID": (("{X}",), ("{H}", "{hv}")),
        "HOLD_END": (("{X}",), ("{H}", "{hv}")),
        "HOLD_VERB": (("{H}",),),
        "SHUN_MID": (("{X}",), ("{Sa}", "{So}", "{sv}")),
        "SHUN_END": (("{X}",), ("{Sa}", "{So}", "{sv}")),
        "SHUN_VERB": (("{Sa}", "{So}"),),
        "PAIR_AFTER": (("{UI}", "{UG}", "{UP}", "{UN}"), ("{VI}", "{VG}", "{VN}", "{VB}")),
        "PAIR_AFTER_NP": (("{UN}",), ("{VI}", "{VN}")),
        "PAIR_BEFORE": (("{UI}", "{UN}"), ("{VI}", "{VG}", "{VN}", "{VB}")),
        "PAIR_FIRST": (("{UI}", "{UN}", "{UP}", "{UG}"), ("{VI}",)),
        "PAIR_VIA": (("{UI}", "{UN}"), ("{VN}",)),
        "PAIR_VIA_END": (("{UN}", "{UG}"), ("{VN}",)),
        "LIST_T": (("{Q}",),),
        "NEVER_IMP": (("{Na}", "{No}"),),
        "NEVER_GER": (("{Na}", "{No}", "{Nn}", "{Nb}", "{N1}"),),
        "NEVER_PRE": (("{Na}", "{No}", "{Nn}", "{Nb}"),),
        "NEVER_MID": (("{Na}", "{No}"),),
        "ALWAYS_IMP": (("{V}",),),
        "ALWAYS_GER": (("{V}",),),
        "ALWAYS_PRE": (("{V}",),),
        "ALWAYS_MID": (("{V}",),),
        "FROM_PRE": (("{F}",),),
        "FROM_POST": (("{F}",),),
        "FROM_FUSED": (("{F}",), ("{X}",)),
    }
    for name, groups in needs.items():
        for template in getattr(ph, name):
            for group in groups:
                assert any(slot in template for slot in group), (name, template, group)
    for key, entries in ph.WORDS.items():
        for entry in entries:
            # word lists hold no place slots (except the revisit form "go to {Xb} again")
            assert "{X" not in entry or entry == "go to {Xb} again", (key, entry)


# -- the extra kinds of phrasing (error analysis of a first model) ------------------------
_CASUAL = re.compile(r"\b(dont|doesnt|cant|isnt|thru|teh|pls|plz|u|ur|b4|n|goto|than|thn)\b|w/o|&")


def _share(pred) -> float:
    return sum(bool(pred(p, s)) for p, s in zip(PAIRS, SKETCHES, strict=True)) / len(PAIRS)


def test_casual_typing_appears_in_a_modest_share() -> None:
    share = _share(lambda p, s: _CASUAL.search(p.sentence))
    assert 0.1 < share < 0.45, share
    for word in ("dont", "thru", "teh", "pls", "u", "b4", "w/o", "goto", "than"):
        assert any(
            re.search(rf"(?<![\w/]){re.escape(word)}(?![\w/])", p.sentence) for p in PAIRS
        ), word


def test_casual_typing_never_touches_place_phrases() -> None:
    from apmdp.lang.synthetic import _Rand, _Realiser, _World

    world = _World.build(CORPUS_PROPOSITIONS)
    real = _Realiser(_Rand(np.random.default_rng(0)), world)
    for _ in range(200):
        places = [real.place(a) for a in ("red_room", "first_floor", "landmark_2")]
        group = real._ellipsis(["red_room", "blue_room"], "and") or ""
        text = (
            f"please go to {places[0]} and then through {places[1]}, don't you {group} {places[2]}"
        )
        out = real._casual(text, 1.0)
        for piece in [*places, group]:
            assert piece in out, (piece, out)
        assert out != text


def _kinds_of(s: Sketch) -> str:
    return " ".join(it.kind for it in s.items)


def test_extra_kinds_appear() -> None:
    def shun_return(p, s):
        it = s.items
        return (
            len(it) == 3
            and _kinds_of(s) in ("shun go go", "shun go settle")
            and it[0].atoms == it[2].atoms
        )

    def hold_then(p, s):
        return _kinds_of(s) in ("hold go go", "hold go settle") and "until" in p.sentence

    def nested(p, s):
        return _kinds_of(s) == "go go go" and re.search(
            r"before (both|either|that)|is last", p.sentence
        )

    def once(p, s):
        return re.match(r"(once|after|when) you('ve| have)? ", p.sentence) and "," not in p.sentence

    def never_first(p, s):
        return s.items[0].kind == "never" and re.search(r"(while|as|when) you ", p.sentence)

    def from_via(p, s):
        return "from" in _kinds_of(s) and re.search(r"via|through|by way of", p.sentence)

    def from_via_settle(p, s):
        return _kinds_of(s) == "from go settle" and re.search(r"via|through", p.sentence)

    def release(p, s):
        return _kinds_of(s) == "shun go" and re.search(
            r"is fine|is ok|or stay|not through|to get to|is allowed|not via", p.sentence
        )

    def avoid_both(p, s):
        return any(it.kind == "never" and len(it.atoms) >= 2 for it in s.items) and re.search(
            r"\bboth\b|as well as| and (avoid|stay away)", p.sentence
        )

    def bare_negation(p, s):
        return "never" in _kinds_of(s) and re.search(
            r"(^|[,.;] )(no|never|not) (the )?\w+|no-go|\bskip\b|stay off|don't use", p.sentence
        )

    def raw_name(p, s):  # read-backs, which name places so by design, aside
        readback = p.sentence == verbalise(s)
        return not readback and re.search(r"\b[a-z]+_[a-z0-9]+\b", p.sentence)

    shares = {
        f.__name__: _share(f)
        for f in (
            shun_return,
            hold_then,
            nested,
            once,
            never_first,
            from_via,
            from_via_settle,
            release,
            avoid_both,
            bare_negation,
            raw_name,
        )
    }
    for name, share in shares.items():
        assert 0.001 < share < 0.15, (name, shares)


def test_extra_kinds_map_to_their_sketches() -> None:
    from apmdp.lang import phrases as ph

    for pair, sketch in zip(PAIRS, SKETCHES, strict=True):
        s = pair.sentence
        kinds = _kinds_of(sketch)
        if " before both of them" in s and kinds == "go go go":
            # "A, then B, and C before both of them": C first
            c = sketch.items[0].atoms[0]
            assert LEX.lift(s).referents[-1] == c, pair
        if re.search(r"from .* via .* and stay there$", s) and "from" in kinds:
            assert kinds.endswith("settle " + kinds.split()[-1]) or kinds.split()[-1] == "settle"
    assert "{Nn}" in " ".join(ph.NEVER_GER) and "{Nb}" in " ".join(ph.GO_AVOID_BOTH)


def test_extra_tables_name_their_places() -> None:
    from apmdp.lang import phrases as ph

    needs = {
        "SHUN_RETURN": ("{A2}", "{B}"),
        "HOLD_RETURN": ("{A2}", "{B}"),
        "NESTED3": ("{P1}", "{P2}", "{P3}"),
        "ONCE_NO_COMMA": ("{P1}", "{P2}"),
        "FROM_VIA": ("{F}", "{B}", "{C}"),
        "VIA_FROM": ("{F}", "{B}", "{C}"),
        "SHUN_RELEASE": ("{A}", "{B}"),
    }
    for name, slots in needs.items():
        for template in getattr(ph, name):
            assert all(slot in template for slot in slots), (name, template)
    for template in ph.NEVER_THEN_STEPS + ph.GO_AVOID_BOTH:
        assert re.search(r"\{N[aobn12]\}", template), template


def test_kinds_from_the_corpus_error_analysis_are_taught() -> None:
    # keeping within a place said as a negated leaving ("don't wander away from X") is an
    # invariant, never an avoidance ("stay away from X" is the avoidance)
    negated = re.compile(
        r"\b(do not|don't|dont|never|without)( ever)? (move|wander|drift|stray|go|navigate|"
        r"travel|fly|head)(ing)? away from"
    )
    # a permission after the goal, with no avoidance said, still forbids the place before it
    permission = re.compile(r"you are free to go to|carry on to|from there you may move on to")
    anywhere = re.compile(r"\b(anywhere|somewhere|any spot) (on|in|at)\b|\bany part of\b")
    seen = Counter()
    for pair, sketch in zip(PAIRS, SKETCHES, strict=True):
        s, kinds = pair.sentence, _kinds_of(sketch)
        if negated.search(s):
            seen["negated"] += 1
            assert "always" in kinds, pair
        if permission.search(s):
            seen["permission"] += 1
            assert kinds.endswith("shun go"), pair
        if anywhere.search(s):
            seen["anywhere"] += 1
    assert all(seen[k] > 0 for k in ("negated", "permission", "anywhere")), seen
