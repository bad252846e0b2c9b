"""`apmdp plan`: the text report, the JSON schema, pictures, errors and exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import apmdp
from apmdp.cli import main
from apmdp.cli_plan import SCHEMA, format_moves, parse_cell
from apmdp.errors import InvalidArgumentError

TOP_KEYS = {
    "schema",
    "command",
    "translation",
    "formula",
    "understood_as",
    "world",
    "method",
    "objective",
    "start",
    "automaton",
    "status",
    "length",
    "actions",
    "cells",
    "automaton_states",
    "expected_steps",
    "success_probability",
    "check",
    "check_reason",
    "note",
    "stats",
}


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict, str]:
    code = main(["plan", *argv, "--json"])
    out, err = capsys.readouterr()
    return code, json.loads(out), err


def test_json_schema_for_ltl(capsys: pytest.CaptureFixture[str]) -> None:
    code, doc, err = run_json(capsys, "--ltl", "F (red_room & F landmark_3)", "--world", "e1")
    assert code == 0 and err == ""
    assert set(doc) == TOP_KEYS
    assert doc["schema"] == SCHEMA
    assert doc["command"] is None and doc["translation"] is None
    assert doc["formula"] == "F (red_room & F landmark_3)"
    assert doc["understood_as"] == "go to red_room, then go to landmark_3"
    assert doc["world"]["name"] == "e1" and doc["world"]["cells"] == 104
    assert doc["status"] == "solved" and doc["check"] is True
    assert doc["length"] == len(doc["actions"]) == len(doc["cells"]) - 1
    assert doc["cells"][0] == [1, 1, 1] == doc["start"]
    # the plan replays in the world and satisfies the formula, independently of the CLI
    world = apmdp.worlds.get("e1")
    at = tuple(doc["cells"][0])
    for action, cell in zip(doc["actions"], doc["cells"][1:], strict=True):
        at = world.step(at, action)
        assert list(at) == cell
    assert apmdp.ltl.holds(
        apmdp.ltl.parse(doc["formula"]),
        [world.label(c) for c in doc["cells"]],
        [world.label(doc["cells"][-1])],
    )
    aut = doc["automaton"]
    assert aut["states"] == 3 and aut["rejecting"] is None
    assert {(e["from"], e["to"], e["guard"]) for e in aut["edges"]} == {
        (0, 1, "red_room"),
        (1, 2, "landmark_3"),
    }
    assert len(doc["automaton_states"]) == len(doc["cells"])
    assert doc["automaton_states"][-1] == aut["accepting"]
    for key in ("backups", "backups_paper", "seconds", "sizes", "paths"):
        assert key in doc["stats"]
    assert doc["stats"]["length"] == doc["length"]


def test_methods_agree_and_objective_paper(capsys: pytest.CaptureFixture[str]) -> None:
    lengths = {}
    for method in ("apmdp", "pmdp", "apmdp-level0"):
        code, doc, _ = run_json(capsys, "--ltl", "F (green_room & F red_room)", "--method", method)
        assert code == 0 and doc["method"] == method and doc["check"]
        lengths[method] = doc["length"]
    assert lengths["pmdp"] <= lengths["apmdp"] == lengths["apmdp-level0"]
    code, doc, _ = run_json(capsys, "--ltl", "F green_room", "--objective", "paper")
    assert code == 0 and doc["objective"] == "paper" and doc["stats"]["objective"] == "paper"


def test_start_option_and_world_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, doc, _ = run_json(capsys, "--ltl", "F red_room", "--start", "4,2,1")
    assert code == 0 and doc["cells"][0] == [4, 2, 1] and doc["start"] == [4, 2, 1]
    assert doc["length"] == 2  # (4,2,1) -> (3,2,1) -> (2,2,1) in room 1
    path = tmp_path / "arena.toml"
    apmdp.worlds.get("drone").save(path)
    code, doc, _ = run_json(capsys, "--ltl", "F red_room", "--world", str(path))
    assert code == 0 and doc["world"]["name"] == "drone" and doc["length"] == 5
    code, doc, _ = run_json(capsys, "--ltl", "F room_30", "--world", "grid:4x4x3:5")
    assert code == 0 and doc["world"]["cells"] == 1275 and doc["check"]


def test_text_report(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["plan", "--ltl", "!blue_room U landmark_1"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    for key in ("formula", "world", "automaton", "plan", "check", "stats"):
        assert any(line.startswith(key) for line in out.splitlines()), key
    assert "0 -> 1  blue_room" in out and "0 -> 2  landmark_1" in out
    assert "check       passed" in out
    assert "start (1, 1, 1)" in out


def test_infeasible_prints_document_and_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    # the only way up is the blue shaft
    code, doc, err = run_json(capsys, "--ltl", "F second_floor & G !blue_room")
    assert code == 1
    assert doc["status"] == "infeasible" and doc["check"] is False
    assert doc["actions"] == [] and doc["length"] is None
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("apmdp: infeasible")


def test_unsupported_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["plan", "--ltl", "G F red_room & G F blue_room"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "plan        unsupported" in out
    assert err.count("\n") == 1 and "unsupported" in err and "recurrence" in err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--ltl", "F pink_room"], "pink_room"),
        (["--ltl", "F (red_room"], "F (red_room"),
        (["--ltl", "F red_room", "--world", "atlantis"], "atlantis"),
        (["--ltl", "F red_room", "--start", "9,9,9"], "(9, 9, 9)"),
        (["--ltl", "F red_room", "--start", "1,2"], "1,2"),
        (["--ltl", "F red_room", "--start", "1,1,2"], "(1, 1, 2)"),  # a wall in E1
        (["--ltl", "F red_room", "go to the red room"], "exactly one"),
        ([], "exactly one"),
    ],
)
def test_bad_input_one_line_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    code = main(["plan", *argv])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("apmdp: error: ")
    assert needle in err


def test_pictures_are_written_atomically(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("matplotlib")
    png, page = tmp_path / "plan.png", tmp_path / "plan.html"
    code, doc, err = run_json(
        capsys, "--ltl", "F landmark_2", "--png", str(png), "--html", str(page)
    )
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    text = page.read_text()
    assert "<canvas" in text and "http://" not in text and "https://" not in text
    assert json.dumps(doc["cells"], separators=(",", ":")) in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.html", "plan.png"]
    assert f"wrote {png}" in err


def test_english_command(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    code, doc, _ = run_json(capsys, "go to the red room, then the second floor")
    assert code == 0
    assert doc["command"] == "go to the red room, then the second floor"
    assert doc["formula"] == "F (red_room & F second_floor)"
    tr = doc["translation"]
    assert tr["grounding"] == {"#0": "red_room", "#1": "second_floor"}
    assert "#0" in tr["lifted_sentence"] and "#1" in tr["lifted_formula"]
    assert doc["status"] == "solved" and doc["check"] and doc["length"] == 8
    code = main(["plan", "go to the pink room"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and "pink room" in err and err.count("\n") == 1


def test_helpers() -> None:
    assert parse_cell("1, 2,3") == (1, 2, 3)
    with pytest.raises(InvalidArgumentError, match="x,y"):
        parse_cell("1,2,3,4")
    cells = [(1, 1, 1), (2, 1, 1), (3, 1, 1), (3, 2, 1)]
    assert format_moves(cells, ["east", "east", "north"]) == [
        "east x2 -> (3, 1, 1)",
        "north -> (3, 2, 1)",
    ]
    assert format_moves(cells[:1], []) == []


def test_unwritable_picture_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    target = blocker / "plan.html"
    code = main(["plan", "--ltl", "F red_room", "--html", str(target)])
    out, err = capsys.readouterr()
    assert code == 2 and out.startswith("formula     F red_room")  # the plan is kept
    assert err.count("\n") == 1 and f"cannot write {str(target)!r}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_the_cli_builds_and_checks_once(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import apmdp.plan.api as api
    import apmdp.plan.task as task_module

    counts = {"check": 0, "parse": 0, "to_automaton": 0}

    def counting(name: str, real):  # type: ignore[no-untyped-def]
        def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
            counts[name] += 1
            return real(*args, **kwargs)

        return wrapper

    monkeypatch.setattr(api, "check", counting("check", api.check))
    monkeypatch.setattr(task_module, "parse", counting("parse", task_module.parse))
    monkeypatch.setattr(
        task_module, "to_automaton", counting("to_automaton", task_module.to_automaton)
    )
    code, doc, _ = run_json(capsys, "--ltl", "F (room_5 & F room_9)")
    assert code == 0 and doc["check"] and doc["length"] == 9
    # the CLI parsed the text; plan() built the automaton from the Formula and checked once
    assert counts == {"check": 1, "parse": 0, "to_automaton": 1}
    assert doc["automaton"]["states"] == 3 and doc["formula"] == "F (room_5 & F room_9)"
