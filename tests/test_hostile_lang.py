"""Hostile and careless commands: never cut, never dropped, refused by name with one line."""

from __future__ import annotations

import subprocess
import sys

import pytest

from apmdp import ltl
from apmdp.errors import TranslationError
from apmdp.lang import load_model

pytest.importorskip("onnxruntime", reason="the shipped model needs the apmdp[lang] runtime")


@pytest.fixture(scope="module")
def model():
    return load_model()


def cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "apmdp.cli", *argv],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_a_long_command_keeps_every_place(model) -> None:
    # the probe's command: 70 words of filler between two places; the encoder used to stop
    # at 64 tokens and plan only the first place
    command = "go to the red room " + "please " * 70 + "then go to the blue room"
    t = model.translate(command)
    assert {"red_room", "blue_room"} <= ltl.parse(t.formula).propositions


def test_a_command_past_the_limit_is_refused_naming_the_limit() -> None:
    command = "go to the red room " + "please " * 200 + "then go to the blue room"
    r = cli("plan", command, "--world", "e1")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "reads at most 128 (max_source_len)" in lines[0]
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert len(lines[0]) < 700  # the command is quoted, not echoed whole


def test_escapes_in_a_command_are_not_echoed_raw() -> None:
    r = cli("plan", "\x1b[2J go to the kitchen \x1b[31m", "--world", "e1")
    assert r.returncode == 2
    assert "\x1b" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("command", "words"),
    [
        ("go to landmark 1 then landmark 7", "'landmark 7'"),
        ("go to the red room, then the black room", "'black room'"),
        ("fly to the fourth floor and then the blue room", "'fourth floor'"),
    ],
)
def test_plan_refuses_a_place_the_world_lacks(command: str, words: str) -> None:
    r = cli("plan", command, "--world", "e1", "--json")
    assert r.returncode == 1
    assert r.stdout == ""  # nothing planned
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("apmdp: refused: ") and words in lines[0]


def test_non_string_commands_are_typed_errors(model) -> None:
    with pytest.raises(TranslationError, match="not a string"):
        model.translate_many([None])  # type: ignore[list-item]


def test_a_typed_placeholder_is_refused_not_dropped(model) -> None:
    # "#1" typed in a command is no place: it was read as the model's own placeholder and
    # silently left out ("go to the red room then #1" -> F red_room)
    with pytest.raises(TranslationError, match="'# 1'"):
        model.translate("go to the red room then #1")
    assert model.translate("go to landmark #3").referents == ("landmark_3",)


def test_a_command_naming_no_place_is_refused_in_a_lenient_batch(model) -> None:
    # strict=False used to raise "the sketch is empty" for the whole batch
    out = model.translate_many(["fly to landmark 2", "fly to the hallway"], strict=False)
    assert out[0].refusal is None and out[0].referents == ("landmark_2",)
    assert out[1].formula == "" and "names none of the world's places" in (out[1].refusal or "")
