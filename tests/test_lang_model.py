"""Models: tiny training runs, translation, checkpoints (corrupt, tampered, malicious)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="torch is the optional extra apmdp[train]")

from apmdp import ltl  # noqa: E402
from apmdp.errors import CheckpointError, TranslationError, UnknownPropositionError  # noqa: E402
from apmdp.lang import DEFAULT_MODEL, load_model, translate  # noqa: E402
from apmdp.lang.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from apmdp.lang.grammar import atom_name  # noqa: E402
from apmdp.lang.model import ModelConfig  # noqa: E402
from apmdp.lang.synthetic import generate  # noqa: E402
from apmdp.lang.train import BASELINE, TrainConfig, train  # noqa: E402

TINY = ModelConfig(embedding=32, hidden=64)
FAST = TrainConfig(epochs=6, batch_size=32, lr=1e-2, threads=1)


@pytest.fixture(scope="module")
def tiny():
    return train(generate(600, seed=1), model=TINY, training=FAST, seed=3, progress=False)


def test_tiny_lifted_model_learns_and_only_names_referents(tiny) -> None:
    sentences = [
        "go to the red room then landmark 2",
        "avoid the blue room until you reach floor 3",
    ]
    out = tiny.translate_many(sentences)
    assert out[0].referents == ("red_room", "landmark_2")
    for t in out:
        names = {atom_name(tok) for tok in t.formula.split()} - {None}
        assert names <= set(t.referents)
        ltl.parse(t.formula)  # constrained decoding always parses
    assert out[0].formula == "F ( red_room & F ( landmark_2 ) )"


def test_propositions_of_another_world(tiny) -> None:
    t = tiny.translate("go to the kitchen then the garage", propositions=["kitchen", "garage"])
    assert set(t.referents) == {"kitchen", "garage"}
    assert {tok for tok in t.formula.split() if tok.islower()} <= {"kitchen", "garage"}
    with pytest.raises(TranslationError, match="names none of the world's places"):
        tiny.translate("please go to the red room now", propositions=["kitchen", "garage"])
    with pytest.raises(TranslationError, match="empty"):
        tiny.translate("  ")
    with pytest.raises(UnknownPropositionError, match="'Bad Name'"):
        tiny.translate("go to x", propositions=["Bad Name"])


def test_training_is_seeded(tiny) -> None:
    again = train(generate(600, seed=1), model=TINY, training=FAST, seed=3, progress=False)
    for (k, a), b in zip(
        tiny.network.state_dict().items(), again.network.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), k


def test_baseline_preset_is_the_reference_model() -> None:
    assert (BASELINE.model.embedding, BASELINE.model.hidden) == (50, 256)
    assert BASELINE.model.reverse_source and not BASELINE.model.lifted
    assert BASELINE.training.batch_size == 1 and BASELINE.training.teacher_forcing == 0.5
    small = ModelConfig(
        lifted=False,
        embedding=8,
        hidden=16,
        bidirectional=False,
        reverse_source=True,
        constrained=False,
    )
    m = train(generate(40, seed=2), preset=BASELINE, model=small, seed=0, progress=False)
    assert m.meta["steps"] == 68  # ceil(1.7 epochs * 40 pairs / batch 1)
    assert isinstance(m.translate("please go to the red room now").formula, str)


def test_checkpoint_roundtrip(tiny, tmp_path: Path) -> None:
    path = tmp_path / "m.pt"
    save_checkpoint(path, tiny)
    assert [p.name for p in tmp_path.iterdir()] == ["m.pt"]
    loaded = load_checkpoint(path)
    s = ["move to landmark 3 while staying on the 2nd floor", "walk into the green room"]
    assert [t.formula for t in loaded.translate_many(s)] == [
        t.formula for t in tiny.translate_many(s)
    ]
    assert loaded.meta["preset"] == "lifted"


def test_corrupt_truncated_and_tampered_checkpoints(tiny, tmp_path: Path) -> None:
    path = tmp_path / "m.pt"
    save_checkpoint(path, tiny)
    data = path.read_bytes()
    (tmp_path / "trunc.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"trunc\.pt"):
        load_checkpoint(tmp_path / "trunc.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="not a loadable"):
        load_checkpoint(tmp_path / "junk.pt")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "missing.pt")
    # a weight changed after saving: the digest no longer matches
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["out.bias"][0] += 1.0
    torch.save(payload, tmp_path / "tampered.pt")
    with pytest.raises(CheckpointError, match="integrity check"):
        load_checkpoint(tmp_path / "tampered.pt")
    # another version, and a config that does not fit the weights
    payload = torch.load(path, weights_only=True)
    payload["version"] = 99
    torch.save(payload, tmp_path / "v99.pt")
    with pytest.raises(CheckpointError, match="version 99"):
        load_checkpoint(tmp_path / "v99.pt")
    payload = torch.load(path, weights_only=True)
    payload["config"]["hidden"] = "big"
    torch.save(payload, tmp_path / "cfg.pt")
    with pytest.raises(CheckpointError, match="'hidden' is 'big'"):
        load_checkpoint(tmp_path / "cfg.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not an apmdp checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_malicious_pickle_runs_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    raw = tmp_path / "evil.pkl"
    raw.write_bytes(pickle.dumps({"state_dict": _Evil(marker)}))
    zipped = tmp_path / "evil.pt"
    torch.save({"format": "apmdp.lang.seq2seq", "config": _Evil(marker)}, zipped)
    # the payload really is armed: plain pickle would run it
    probe = tmp_path / "probe"
    pickle.loads(pickle.dumps(_Evil(probe)))
    assert probe.exists()
    for path in (raw, zipped):
        with pytest.raises(CheckpointError, match="not a loadable"):
            load_checkpoint(path)
        with pytest.raises(CheckpointError):
            load_model(path)
    assert not marker.exists()


def test_shipped_default_model() -> None:
    assert DEFAULT_MODEL.is_file(), "the default model ships with the package"
    assert DEFAULT_MODEL.stat().st_size < 3 * 1024 * 1024
    model = load_model()
    assert model.meta["data"] == "synthetic"
    cases = {
        "go to the red room, then landmark 1": "F ( red_room & F ( landmark_1 ) )",
        "Go to landmark 1 after the red room.": "F ( red_room & F ( landmark_1 ) )",
        "avoid the blue room until you reach landmark one": "~ ( blue_room ) U ( landmark_1 )",
        "navigate to the 2nd floor": "F ( second_floor )",
        "go to landmark 2 avoiding the green room": "F ( landmark_2 ) & G ( ~ ( green_room ) )",
        "go to landmark 3 without leaving the first floor": "F ( landmark_3 ) & G ( first_floor )",
    }
    for sentence, want in cases.items():
        assert str(translate(sentence)) == want, sentence
    assert translate("please go to the red room now").parse() == ltl.parse("F red_room")


def test_import_without_torch_and_clear_error(tmp_path: Path) -> None:
    # the shipped model runs on ONNX Runtime; a .pt checkpoint needs torch (apmdp[train])
    checkpoint = tmp_path / "m.pt"
    checkpoint.write_bytes(b"not read: torch is missing")
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "import apmdp, apmdp.lang\n"
        "from apmdp.errors import MissingDependencyError\n"
        "try:\n"
        f"    apmdp.lang.translate('go to the red room', model={str(checkpoint)!r})\n"
        "except MissingDependencyError as e:\n"
        "    print('ERR', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "ERR" in out.stdout and "pip install 'apmdp[train]'" in out.stdout, out.stderr
