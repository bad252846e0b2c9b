"""The `apmdp lang` and `apmdp translate` commands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="torch is the optional extra apmdp[lang]")

from apmdp.cli import build_parser, main
from apmdp.lang.corpus import Pair, write_pairs


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("m") / "model.pt"
    rc = main(
        [
            "lang",
            "train",
            "--synthetic",
            "--synthetic-size",
            "300",
            "--epochs",
            "2",
            "--seed",
            "1",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0 and out.is_file()
    return out


def test_every_subcommand_registers() -> None:
    parser = build_parser()
    args = parser.parse_args(["translate", "go to x", "--json"])
    assert args.func is not None and args.sentence == ["go to x"]
    with pytest.raises(SystemExit):
        parser.parse_args(["lang", "train", "--out", "x.pt"])  # needs --corpus or --synthetic


def test_eval_prints_accuracies_and_writes_errors(model: Path, tmp_path: Path, capsys) -> None:
    pairs = tmp_path / "p.tsv"
    write_pairs(
        pairs,
        [
            Pair("please go to the red room now", "F ( red_room )"),
            Pair("please go to the red room now", "F ( blue_room )"),
        ],
    )
    errors = tmp_path / "errors.json"
    rc = main(
        [
            "lang",
            "eval",
            "--model",
            str(model),
            "--pairs",
            str(pairs),
            "--json",
            "--errors",
            str(errors),
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n"] == 2 and summary["exact"] <= 0.5 and summary["semantic"] <= 0.5
    written = json.loads(errors.read_text())
    assert any(e["gold"] == "F ( blue_room )" for e in written)


def test_translate_and_errors(model: Path, capsys) -> None:
    assert (
        main(["translate", "please go to the red room now", "--model", str(model), "--json"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["referents"] == ["red_room"] and "red_room" in out["formula"]
    assert main(["translate", "go to the kitchen", "--model", str(model)]) == 2
    assert "names none of the world's places" in capsys.readouterr().err
    assert main(["translate", "go to x", "--model", str(model) + ".missing"]) == 2
    assert "cannot read checkpoint" in capsys.readouterr().err


def test_translate_reads_back_and_refuses_what_it_cannot_place(model: Path, capsys) -> None:
    assert main(["translate", "go to the red room", "--model", str(model)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert (
        "red_room" in lines[0] and lines[1].startswith("  understood: ") and "red_room" in lines[1]
    )
    assert (
        main(["translate", "go to the red room and then the kitchen", "--model", str(model)]) == 1
    )
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("apmdp: refused: ") and "'kitchen'" in err[0]


def test_plan_refuses_a_command_it_cannot_cover(model: Path, capsys) -> None:
    command = "go to landmark 1 then landmark 7"
    assert main(["plan", command, "--model", str(model), "--json"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""  # nothing planned, no document for a task that was not understood
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "'landmark 7'" in err[0]
