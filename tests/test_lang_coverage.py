"""Coverage by construction: a sketch model gives every named place a role, or refuses."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="torch is the optional extra apmdp[lang]")

from apmdp import ltl  # noqa: E402
from apmdp.errors import CoverageError, TranslationError  # noqa: E402
from apmdp.lang.evaluate import dropped_places  # noqa: E402
from apmdp.lang.model import ModelConfig  # noqa: E402
from apmdp.lang.sketch import parse_sketch  # noqa: E402
from apmdp.lang.synthetic import generate_sketches  # noqa: E402
from apmdp.lang.train import SKETCH, TrainConfig, train  # noqa: E402

TINY = ModelConfig(
    embedding=16, hidden=32, target="sketch", coverage=True, max_source_len=128, max_target_len=40
)
FAST = TrainConfig(epochs=2, batch_size=32, lr=1e-2, threads=1)


@pytest.fixture(scope="module")
def tiny():
    return train(
        generate_sketches(1500, seed=2),
        preset=SKETCH,
        model=TINY,
        training=FAST,
        seed=4,
        progress=False,
    )


# Commands typed for this test (not from the grammar), naming 1 to 6 places.
COMMANDS = [
    "go to the red room",
    "red room first, landmark 2 after that, and the green room at the end",
    "stop at landmark 1 and landmark 3 whichever order but stay away from the blue room",
    "keep clear of the purple room, the orange room and landmark 2 while heading to floor 3",
    "go through the red room or the yellow room to the blue room then the green room and "
    "landmark 1, never the third floor",
    "landmark 1, landmark 2, landmark 3, the red room, the blue room, the green room",
]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_named_place_gets_a_role(tiny, command: str) -> None:
    t = tiny.translate(command)
    assert t.sketch is not None
    assert set(parse_sketch(t.sketch).places) == set(t.referents)
    formula = ltl.parse(t.formula)
    assert dropped_places(t, formula) == ()
    assert t.understood_as


def test_the_origin_is_a_role_not_a_drop(tiny) -> None:
    # whatever the tiny model makes of it, every place is in the formula or marked "from"
    t = tiny.translate("go from the blue room to landmark 3")
    assert dropped_places(t, ltl.parse(t.formula)) == ()


@pytest.mark.parametrize(
    ("command", "words"),
    [
        ("go to the red room then the kitchen", ["kitchen"]),
        ("go to the black room and then landmark 1", ["black room"]),
        ("visit landmark 7 after the red room", ["landmark 7"]),
        ("go to the fourth floor, avoiding the blue room", ["fourth floor"]),
    ],
)
def test_places_the_world_does_not_have_are_refused_by_name(tiny, command, words) -> None:
    with pytest.raises(CoverageError) as info:
        tiny.translate(command)
    for w in words:
        assert repr(w) in str(info.value)
    assert list(info.value.words) == words


def test_anaphora_is_not_an_unknown_place(tiny) -> None:
    t = tiny.translate("go to the red room and wait in that room")
    assert t.referents == ("red_room",)


def test_long_commands_are_refused_with_the_limit_not_truncated(tiny) -> None:
    command = "go to the red room " + "please " * 130 + "then go to the blue room"
    with pytest.raises(TranslationError, match=r"reads at most 128 \(max_source_len\)"):
        tiny.translate(command)
    out = tiny.translate_many([command, "go to the red room"], strict=False)
    assert out[0].refusal is not None and out[0].formula == ""
    assert out[1].refusal is None and out[1].formula


def test_error_messages_quote_a_bounded_escaped_command(tiny) -> None:
    command = "\x1b[31mgo to the kitchen\x1b[0m " + "x" * 1000
    with pytest.raises(TranslationError) as info:
        tiny.translate(command)
    message = str(info.value)
    assert "\x1b" not in message
    assert len(message) < 700


def test_more_places_than_the_model_can_write_is_refused(tiny) -> None:
    props = [f"room_{k}" for k in range(12)]
    command = "visit " + ", then ".join(f"room {k}" for k in range(12))
    assert tiny.max_places == 6  # the most places of a training command
    with pytest.raises(CoverageError, match="handles at most 6"):
        tiny.translate(command, propositions=props)
    seven = "visit " + ", then ".join(f"room {k}" for k in range(7))
    with pytest.raises(CoverageError, match="names 7 places"):
        tiny.translate(seven, propositions=props)


def test_sketch_training_is_reproducible_bit_for_bit(tiny) -> None:
    again = train(
        generate_sketches(1500, seed=2),
        preset=SKETCH,
        model=TINY,
        training=FAST,
        seed=4,
        progress=False,
    )
    assert again.source_vocab.itos == tiny.source_vocab.itos
    assert again.target_vocab.itos == tiny.target_vocab.itos
    ours, theirs = tiny.network.state_dict(), again.network.state_dict()
    assert list(ours) == list(theirs)
    for name in ours:
        assert torch.equal(ours[name], theirs[name]), name
