"""The shipped default model: the issue's commands, composition, read-back round trips."""

from __future__ import annotations

import numpy as np
import pytest

from apmdp import ltl
from apmdp.errors import CoverageError
from apmdp.lang import load_model
from apmdp.lang.evaluate import corpus_alphabet, dropped_places
from apmdp.lang.lifting import CORPUS_PROPOSITIONS
from apmdp.lang.sketch import Item, Sketch, parse_sketch, verbalise

# the shipped model runs on the language runtime (installed by make test)
pytest.importorskip("onnxruntime", reason="the shipped model needs the apmdp[lang] runtime")

ALPHABET = corpus_alphabet()


@pytest.fixture(scope="module")
def model():
    return load_model()


def same(a: str, b: str) -> bool:
    return ltl.equivalent(ltl.parse(a), ltl.parse(b), alphabet=ALPHABET)


# The four commands that opened the issue, then commands typed for this test (phrasings
# kept apart from the training grammar and from the development sets).
COMMANDS = [
    (
        "go to the red room, then the blue room, then landmark 3",
        "F (red_room & F (blue_room & F landmark_3))",
    ),
    (
        "go to landmark 1 but never enter the red room or the blue room",
        "F landmark_1 & G !red_room & G !blue_room",
    ),
    ("visit the green room and the yellow room in any order", "F green_room & F yellow_room"),
    ("stay on the first floor until you reach the green room", "first_floor U green_room"),
    (
        "landmark 2, then landmark 1, then the orange room",
        "F (landmark_2 & F (landmark_1 & F orange_room))",
    ),
    (
        "avoid the purple room until landmark 3, then go to the red room",
        "!purple_room U (landmark_3 & F red_room)",
    ),
    ("go to the blue room and stay there", "F G blue_room"),
    (
        "head to the green room via the yellow room or the red room",
        "F ((yellow_room | red_room) & F green_room)",
    ),
    ("go from the red room to landmark 2", "F landmark_2"),
    # kinds found in the error analysis of the corpus (session 5), in this test's own words
    ("go to the purple room but do not walk away from floor 3", "F purple_room & G third_floor"),
    (
        "go to landmark 2 while avoiding the red room until you are at the landmark",
        "!red_room U landmark_2",
    ),
    ("go to landmark1 then landmark3", "F (landmark_1 & F landmark_3)"),
    ("head to any location on the third floor", "F third_floor"),
    (
        "go to the yellow room, but make sure that landmark 2 is visited first",
        "F (landmark_2 & F yellow_room)",
    ),
    (
        "go to landmark 3, and after you get there you are permitted to enter the blue room",
        "!blue_room U landmark_3",
    ),
]


@pytest.mark.parametrize(("command", "gold"), COMMANDS)
def test_commands_translate_to_the_intended_task(model, command: str, gold: str) -> None:
    t = model.translate(command)
    assert same(t.formula, gold), (command, t.formula, t.sketch)
    assert dropped_places(t, ltl.parse(t.formula)) == ()
    assert t.understood_as


def test_a_place_the_world_lacks_is_refused(model) -> None:
    with pytest.raises(CoverageError, match="'landmark 9'"):
        model.translate("go to the red room then landmark 9")


def random_sketch(rng: np.random.Generator) -> Sketch:
    """A random sketch of the fragment over 1 to 6 of the corpus' propositions."""
    rooms_and_marks = [p for p in CORPUS_PROPOSITIONS if not p.endswith("_floor")]
    floors = [p for p in CORPUS_PROPOSITIONS if p.endswith("_floor")]
    pool = list(rng.permutation(rooms_and_marks))
    items: list[Item] = []
    if rng.random() < 0.3:
        items.append(Item("shun", (pool.pop(),)))
        items.append(Item("go", (pool.pop(),)))
    for _ in range(int(rng.integers(1, 4))):
        kind = str(rng.choice(["go", "go", "any"]))
        if kind == "any":
            items += [Item("any", (pool.pop(),)), Item("any", (pool.pop(),))]
            if rng.random() < 0.5:
                break
        else:
            k = 2 if rng.random() < 0.25 else 1
            items.append(Item("go", tuple(pool.pop() for _ in range(k))))
    if rng.random() < 0.2 and items[-1].kind == "go":
        items[-1] = Item("settle", items[-1].atoms)
    if rng.random() < 0.4:
        items.append(Item("never", tuple(pool.pop() for _ in range(int(rng.integers(1, 3))))))
    if rng.random() < 0.3:
        items.append(Item("always", (str(rng.choice(floors)),)))
    sketch = parse_sketch(" ".join(Sketch(tuple(items)).tokens()))
    return sketch if len(sketch.places) <= 6 else random_sketch(rng)  # the trained range


def test_reading_back_then_translating_gives_the_same_task(model) -> None:
    rng = np.random.default_rng(11)
    wrong = []
    n = 100
    for _ in range(n):
        sketch = random_sketch(rng)
        text = verbalise(sketch)
        t = model.translate(text)
        if not ltl.equivalent(t.parse(), sketch.formula()):
            wrong.append((text, t.sketch, str(sketch)))
    assert not wrong, wrong
