"""Lifting referring expressions to placeholders, and grounding back."""

from __future__ import annotations

import hypothesis.strategies as st
from hypothesis import given, settings

from apmdp.lang.lifting import (
    CORPUS_PROPOSITIONS,
    Lexicon,
    expressions,
    ground,
    lift_formula,
    unplaced_words,
)
from apmdp.lang.synthetic import TEMPLATES, generate, surface
from apmdp.lang.tokens import words

LEX = Lexicon()


def test_words_splits_contractions_and_punctuation() -> None:
    assert words("Don't enter Room 2.") == ["do", "n't", "enter", "room", "2", "."]


def test_paraphrases_of_corpus_names() -> None:
    cases = {
        "head for landmark one": ("landmark_1",),
        "go to the 2nd floor": ("second_floor",),
        "go to level 1": ("first_floor",),
        "reach floor three": ("third_floor",),
        "find the third landmark": ("landmark_3",),
        "enter the red area": ("red_room",),
        "climb up to the twond floor": ("second_floor",),
        "go to landark 2": ("landmark_2",),
    }
    for sentence, refs in cases.items():
        lifted = LEX.lift(sentence)
        assert lifted.referents == refs, sentence
        assert lifted.tokens[-1] == "#0", sentence


def test_order_of_mention_repeats_and_determiners() -> None:
    lifted = LEX.lift("After the blue room, go to landmark 2 and back to the blue room.")
    assert lifted.referents == ("blue_room", "landmark_2")
    assert lifted.text == "after #0 , go to #1 and back to #0 ."
    assert [s[2] for s in lifted.spans] == [0, 1, 0]


def test_coordinated_bare_index() -> None:
    lifted = LEX.lift("avoid the second and third floor")
    assert lifted.referents == ("second_floor", "third_floor")
    # "first" as an adverb is no floor
    assert LEX.lift("first go to the red room").referents == ("red_room",)


def test_world_names_of_other_shapes() -> None:
    lex = Lexicon(["kitchen", "room_3", "dining_hall", "floor_2"])
    lifted = lex.lift("go from the kitchen to room three, then the dining hall on level 2")
    assert lifted.referents == ("kitchen", "room_3", "dining_hall", "floor_2")
    assert ("room", "number", "3") in expressions("room_3")


def test_lift_formula_and_ground() -> None:
    refs = ("red_room", "landmark_1")
    lifted = lift_formula("F ( landmark_1 & ~red_room )", refs)
    assert lifted == ["F", "(", "#1", "&", "~#0", ")"]
    assert ground(lifted, refs) == "F ( landmark_1 & ~red_room )"
    assert lift_formula("F ( blue_room )", refs) is None


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_synthetic_pairs_lift_and_ground_back(seed: int) -> None:
    (pair,) = generate(1, seed=seed)
    lifted = LEX.lift(pair.sentence)
    template = lift_formula(pair.formula, lifted.referents)
    assert template is not None, (pair, lifted)
    assert ground(template, lifted.referents) == pair.formula
    assert " ".join(template) in {
        t.format(a=a, b=b) for t in TEMPLATES.values() for a in ("#0", "#1") for b in ("#0", "#1")
    }


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(CORPUS_PROPOSITIONS), st.integers(0, 2**32 - 1))
def test_every_surface_form_lifts_to_its_name(name: str, seed: int) -> None:
    import numpy as np

    text = surface(name, np.random.default_rng(seed))
    assert LEX.lift(f"go to {text} now").referents == (name,), text


def test_index_typed_without_a_space() -> None:
    for sentence, refs in {
        "fly over to landmark3 please": ("landmark_3",),
        "floor2 first, then level1": ("second_floor", "first_floor"),
    }.items():
        assert LEX.lift(sentence).referents == refs, sentence
    assert Lexicon(["room_4"]).lift("enter room4").referents == ("room_4",)


def test_a_typed_placeholder_is_never_a_placeholder() -> None:
    # "#2" typed by a user is "#" and "2": part of "landmark #2", else a phrase naming nothing
    assert LEX.lift("check landmark #2").text == "check #0"
    lifted = LEX.lift("visit the yellow room and then #1")
    assert lifted.referents == ("yellow_room",)
    assert lifted.text == "visit #0 and then # 1"
    assert unplaced_words(lifted.tokens) == ["# 1"]


def test_the_landmark_refers_back_to_the_one_named() -> None:
    lifted = LEX.lift(
        "head for landmark two but keep out of the orange room till you get to the landmark"
    )
    assert lifted.referents == ("landmark_2", "orange_room")
    assert lifted.tokens[-1] == "#0"
    # "the floor" after one floor; "the room" with two rooms named is ambiguous: not lifted
    assert LEX.lift("go up to level 3 and stay on the floor").tokens[-1] == "#0"
    two = LEX.lift("go to the red room, then the green room, then back to the room")
    assert two.referents == ("red_room", "green_room") and two.tokens[-1] == "room"
    # nothing named before it, or more words after the noun: no antecedent
    assert LEX.lift("go to the landmark").referents == ()
    assert LEX.lift("go to landmark 1 then the landmark near it").tokens[-3:] == (
        "landmark",
        "near",
        "it",
    )
