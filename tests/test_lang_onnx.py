"""ONNX export and the ONNX Runtime backend: same formulas as torch, safe loading, no torch.

The equivalence checks run on every command of the hand-written development sets
(``benches/data/lang_dev_a.tsv`` and ``lang_dev_b.tsv``), for a tiny sketch model trained
here and for the shipped default (its checkpoint against its export).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is the optional extra apmdp[train]")
pytest.importorskip("onnxruntime", reason="onnxruntime is the optional extra apmdp[lang]")
pytest.importorskip("onnxscript", reason="the ONNX exporter is in the optional extra apmdp[train]")

from apmdp import limits  # noqa: E402
from apmdp.cli import main  # noqa: E402
from apmdp.errors import CheckpointError, InvalidArgumentError  # noqa: E402
from apmdp.lang import DEFAULT_CHECKPOINT, DEFAULT_MODEL, load_model  # noqa: E402
from apmdp.lang import onnx_backend as ob  # noqa: E402
from apmdp.lang.backend import greedy_decode  # noqa: E402
from apmdp.lang.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from apmdp.lang.corpus import read_tagged_pairs  # noqa: E402
from apmdp.lang.export import export_checkpoint  # noqa: E402
from apmdp.lang.model import ModelConfig  # noqa: E402
from apmdp.lang.synthetic import generate_sketches  # noqa: E402
from apmdp.lang.torch_backend import TorchBackend  # noqa: E402
from apmdp.lang.train import SKETCH, TrainConfig, train  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEV_SETS = [ROOT / "benches" / "data" / f"lang_dev_{k}.tsv" for k in ("a", "b")]
TINY = ModelConfig(
    embedding=16, hidden=32, target="sketch", coverage=True, max_source_len=128, max_target_len=40
)
FAST = TrainConfig(epochs=2, batch_size=32, lr=1e-2, threads=1)
EXPORT_COMMAND = "apmdp lang export --model python/apmdp/lang/data/default.pt"


def dev_commands() -> list[str]:
    return [p.sentence for path in DEV_SETS for p, _ in read_tagged_pairs(path)]


@pytest.fixture(scope="module")
def tiny():
    return train(
        generate_sketches(1500, seed=5),
        preset=SKETCH,
        model=TINY,
        training=FAST,
        seed=6,
        progress=False,
        meta={"data": "synthetic"},
    )


@pytest.fixture(scope="module")
def exported(tiny, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny model saved as a checkpoint and exported with the CLI into a folder."""
    folder = tmp_path_factory.mktemp("export")
    pt = folder / "tiny.pt"
    save_checkpoint(pt, tiny)
    assert main(["lang", "export", "--model", str(pt), "--out", f"{folder}/", "--quiet"]) == 0
    manifest = folder / "tiny.json"
    assert sorted(p.name for p in folder.iterdir()) == [
        "tiny.decoder.onnx",
        "tiny.encoder.onnx",
        "tiny.json",
        "tiny.pt",
    ]
    return manifest


def same_translations(a, b) -> list[str]:
    """The commands on which two lists of translations differ (formula or refusal)."""
    return [
        x.sentence
        for x, y in zip(a, b, strict=True)
        if (x.formula, x.refusal, x.lifted_formula) != (y.formula, y.refusal, y.lifted_formula)
    ]


# -- equivalence -----------------------------------------------------------------------------


def test_onnx_gives_the_torch_formulas_on_every_dev_command(tiny, exported: Path) -> None:
    commands = dev_commands()
    assert len(commands) >= 300
    onnx_model = load_model(exported)
    assert onnx_model.backend.name == "onnx" and tiny.backend.name == "torch"
    by_torch = tiny.translate_many(commands, strict=False)  # batched
    by_onnx = [onnx_model.translate_many([c], strict=False)[0] for c in commands]  # one by one
    assert same_translations(by_torch, by_onnx) == []
    assert sum(t.refusal is None for t in by_onnx) > 0
    assert onnx_model.parameter_count() == tiny.parameter_count()
    assert onnx_model.meta == load_checkpoint(exported.with_suffix(".pt")).meta


def _reference_greedy(
    net,
    src,
    lengths,
    *,
    bos: int,
    eos: int,
    grammar,
    referents: Sequence[Collection[str] | None] | None,
) -> list[list[int]]:
    """``Seq2Seq.greedy`` as it was before the backend split (all in torch)."""
    batch = src.size(0)
    enc, keys, state = net.encode(src, lengths)
    mask = src != 0
    prev = torch.full((batch,), bos, dtype=torch.long)
    out: list[list[int]] = [[] for _ in range(batch)]
    done = [False] * batch
    states = [grammar.start() for _ in range(batch)]
    limit = net.config.max_target_len
    for t in range(limit):
        logits, state = net._step(prev, state, enc, keys, mask)
        allowed = torch.zeros_like(logits, dtype=torch.bool)
        for b in range(batch):
            refs = referents[b] if referents is not None else None
            ids = grammar.allowed(states[b], limit - t, refs)
            allowed[b, ids or [eos]] = True
        logits = logits.masked_fill(~allowed, float("-inf"))
        choice = logits.argmax(-1)
        for b in range(batch):
            if done[b]:
                continue
            tok = int(choice[b])
            states[b] = grammar.step(states[b], tok)
            if tok == eos:
                done[b] = True
            else:
                out[b].append(tok)
        if all(done):
            break
        prev = choice
    return out


def test_torch_backend_decodes_bit_for_bit_as_before(tiny) -> None:
    examples = [tiny.example(c) for c in dev_commands()]
    examples = [ex for ex in examples if ex.referents and len(ex.referents) <= tiny.max_places]
    src, lengths = tiny.source_ids([ex.source for ex in examples])
    refs = [tiny._allowed_atoms(ex, frozenset()) for ex in examples]
    kw = {"bos": tiny.target_vocab.bos, "eos": tiny.target_vocab.eos, "grammar": tiny.grammar}
    with torch.inference_mode():
        before = _reference_greedy(
            tiny.network, torch.from_numpy(src), torch.from_numpy(lengths), referents=refs, **kw
        )
    now = greedy_decode(
        TorchBackend(tiny.network),
        src,
        lengths,
        max_len=tiny.config.max_target_len,
        referents=refs,
        **kw,
    )
    assert now == before
    # the network's own entry point goes through the same loop
    again = tiny.network.greedy(
        torch.from_numpy(src), torch.from_numpy(lengths), referents=refs, **kw
    )
    assert again == before


def test_shipped_export_is_the_shipped_checkpoint_and_agrees_with_it() -> None:
    assert DEFAULT_MODEL.is_file(), "the default model ships as an ONNX export"
    if not DEFAULT_CHECKPOINT.is_file():
        pytest.skip("the checkpoint is in the repository, not in the wheel")
    onnx_model = load_model()
    torch_model = load_model(DEFAULT_CHECKPOINT)
    assert onnx_model.backend.name == "onnx" and torch_model.backend.name == "torch"
    assert onnx_model.origin["checkpoint_digest"] == torch_model.origin["digest"], (
        f"{DEFAULT_MODEL.name} was exported from another checkpoint than {DEFAULT_CHECKPOINT}: "
        f"re-export it with `{EXPORT_COMMAND}`"
    )
    commands = dev_commands()
    assert (
        same_translations(
            torch_model.translate_many(commands, strict=False),
            onnx_model.translate_many(commands, strict=False),
        )
        == []
    )


def test_export_is_deterministic_and_verified(tiny, exported: Path, tmp_path: Path) -> None:
    again = export_checkpoint(exported.with_suffix(".pt"), tmp_path / "again.json")
    assert again == tmp_path / "again.json"
    for graph in ob.GRAPHS:
        first = ob.graph_path(exported, graph).read_bytes()
        assert ob.graph_path(again, graph).read_bytes() == first, graph
    a, b = json.loads(exported.read_text()), json.loads(again.read_text())
    assert a["graphs"]["encoder"]["sha256"] == b["graphs"]["encoder"]["sha256"]
    assert (
        a["export"]["checkpoint_digest"]
        == load_checkpoint(exported.with_suffix(".pt")).origin["digest"]
    )
    with pytest.raises(InvalidArgumentError, match="must be a folder or a manifest"):
        export_checkpoint(exported.with_suffix(".pt"), tmp_path / "model.onnx")


def test_export_names_its_missing_dependencies(tiny, tmp_path: Path, monkeypatch) -> None:
    import importlib.util

    from apmdp.errors import MissingDependencyError
    from apmdp.lang.export import export_onnx

    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(MissingDependencyError, match=r"onnx and onnxscript.*apmdp\[train\]"):
        export_onnx(tiny, tmp_path / "m.json")
    assert list(tmp_path.iterdir()) == []


def test_dynamic_batch_and_source_length(exported: Path) -> None:
    model = load_model(exported)
    backend = model.backend
    for batch, width in ((1, 1), (3, 17), (7, 128)):
        src = np.full((batch, width), 5, dtype=np.int64)
        lengths = np.full((batch,), width, dtype=np.int64)
        enc, _, state = backend.encode(src, lengths)
        assert enc.shape == (batch, width, 2 * TINY.hidden) and state.shape == (batch, TINY.hidden)


# -- the file as data: size, digests, signature ---------------------------------------------


def _copy(exported: Path, folder: Path, name: str = "m") -> Path:
    manifest = folder / f"{name}.json"
    text = exported.read_text().replace(f'"{exported.stem}.', f'"{name}.')
    manifest.write_text(text)
    for g in ob.GRAPHS:
        ob.graph_path(manifest, g).write_bytes(ob.graph_path(exported, g).read_bytes())
    data = json.loads(text)
    data["digest"] = ob.manifest_digest(data)
    manifest.write_text(json.dumps(data))
    return manifest


def _edit(manifest: Path, change, *, redigest: bool = True) -> None:
    data = json.loads(manifest.read_text())
    change(data)
    if redigest:
        data["digest"] = ob.manifest_digest(data)
    manifest.write_text(json.dumps(data))


def _regraph(manifest: Path, graph: str, data: bytes) -> None:
    """Replace a graph file and record it in the manifest (as a careful forger would)."""
    ob.graph_path(manifest, graph).write_bytes(data)

    def change(m: dict) -> None:
        m["graphs"][graph].update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())

    _edit(manifest, change)


def test_a_copy_loads(exported: Path, tmp_path: Path) -> None:
    m = _copy(exported, tmp_path)
    model = ob.load_export(m)
    assert model.translate("go to the red room").referents == ("red_room",)
    assert model.origin["kind"] == "onnx"


def test_truncated_corrupt_and_missing_graphs(exported: Path, tmp_path: Path) -> None:
    m = _copy(exported, tmp_path)
    enc = ob.graph_path(m, "encoder")
    data = enc.read_bytes()
    enc.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"m\.encoder\.onnx' is \d+ bytes.*truncated"):
        ob.load_export(m)
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    enc.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match=r"m\.encoder\.onnx' fails its integrity check"):
        ob.load_export(m)
    enc.unlink()
    with pytest.raises(CheckpointError, match=r"cannot read encoder graph .*m\.encoder\.onnx"):
        ob.load_export(m)
    with pytest.raises(CheckpointError, match=r"cannot read encoder graph .*m\.encoder\.onnx"):
        load_model(m)
    with pytest.raises(CheckpointError, match=r"cannot read model export .*gone\.json"):
        load_model(tmp_path / "gone.json")


def test_corrupt_graph_with_forged_digest_is_not_loadable(exported: Path, tmp_path: Path) -> None:
    m = _copy(exported, tmp_path)
    data = ob.graph_path(m, "decoder").read_bytes()
    _regraph(m, "decoder", data[: len(data) // 3])
    with pytest.raises(CheckpointError, match=r"m\.decoder\.onnx' is not a loadable ONNX graph"):
        ob.load_export(m)
    _regraph(m, "decoder", b"\x08\x07" + b"\xff" * 100)
    with pytest.raises(CheckpointError, match=r"m\.decoder\.onnx' is not a loadable ONNX graph"):
        ob.load_export(m)


def test_foreign_and_mismatched_graphs(exported: Path, tmp_path: Path) -> None:
    m = _copy(exported, tmp_path)
    # the decoder's graph where the encoder's should be: another signature
    _regraph(m, "encoder", ob.graph_path(exported, "decoder").read_bytes())
    with pytest.raises(CheckpointError, match=r"m\.encoder\.onnx' is not an apmdp encoder graph"):
        ob.load_export(m)
    # a manifest whose config does not fit the graphs
    m = _copy(exported, tmp_path, "h")
    _edit(m, lambda d: d["config"].update(hidden=48))
    with pytest.raises(CheckpointError, match=r"h\.encoder\.onnx': encoder output 'enc'.*96"):
        ob.load_export(m)
    # a target vocabulary one word longer than the graph's logits
    m = _copy(exported, tmp_path, "t")
    _edit(m, lambda d: d["target_vocab"].append("extra_word"))
    with pytest.raises(CheckpointError, match=r"t\.decoder\.onnx': decoder output 'logits'"):
        ob.load_export(m)
    # a source vocabulary longer than the graph's embedding: the probe step fails
    m = _copy(exported, tmp_path, "s")
    _edit(m, lambda d: d["source_vocab"].extend(f"w{i}" for i in range(50)))
    with pytest.raises(CheckpointError, match=r"s\.encoder\.onnx' failed to run"):
        ob.load_export(m)


def test_external_data_is_refused(exported: Path, tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    secret = tmp_path / "secret.bin"
    secret.write_bytes(b"\0" * 64)
    w = helper.make_tensor("w", TensorProto.FLOAT, [16], np.zeros(16, np.float32).tobytes(), True)
    w.ClearField("raw_data")
    w.data_location = TensorProto.EXTERNAL
    for key, value in (("location", "secret.bin"), ("offset", "0"), ("length", "64")):
        entry = w.external_data.add()
        entry.key, entry.value = key, value
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [16])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [16])
    graph = helper.make_graph([helper.make_node("Add", ["x", "w"], ["y"])], "g", [x], [y], [w])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", ob.OPSET)])
    m = _copy(exported, tmp_path)
    _regraph(m, "encoder", model.SerializeToString())
    with pytest.raises(CheckpointError, match=r"m\.encoder\.onnx' is not a loadable ONNX graph"):
        ob.load_export(m)


def test_manifest_checks(exported: Path, tmp_path: Path, monkeypatch) -> None:
    m = _copy(exported, tmp_path)
    _edit(m, lambda d: d["meta"].update(data="edited"), redigest=False)
    with pytest.raises(CheckpointError, match=r"m\.json' fails its integrity check"):
        ob.load_export(m)
    m = _copy(exported, tmp_path)
    _edit(m, lambda d: d["graphs"]["encoder"].update(file="../m.encoder.onnx"))
    with pytest.raises(CheckpointError, match=r"must be the file 'm\.encoder\.onnx' beside"):
        ob.load_export(m)
    _edit(m, lambda d: d.update(version=2))
    with pytest.raises(CheckpointError, match="export version '2'"):
        ob.load_export(m)
    m = _copy(exported, tmp_path)
    _edit(m, lambda d: d.update(source_vocab=[f"w{i}" for i in range(limits.VOCAB_WORDS + 1)]))
    with pytest.raises(CheckpointError, match="source_vocab is 100001 words"):
        ob.load_export(m)
    m.write_text("[1, 2")
    with pytest.raises(CheckpointError, match="not a JSON manifest"):
        ob.load_export(m)
    m.write_text(json.dumps({"weights": [1, 2]}))
    with pytest.raises(CheckpointError, match="is not an apmdp model export"):
        ob.load_export(m)
    m.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(CheckpointError, match="not a JSON manifest"):
        ob.load_export(m)
    m = _copy(exported, tmp_path)
    monkeypatch.setattr(ob, "MAX_MANIFEST_BYTES", 100)
    with pytest.raises(CheckpointError, match=r"model manifest .*m\.json' is \d+ bytes; the limit"):
        ob.load_export(m)
    monkeypatch.undo()
    monkeypatch.setattr(limits, "CHECKPOINT_FILE_BYTES", 1000)
    with pytest.raises(CheckpointError, match=r"encoder graph .*m\.encoder\.onnx' is \d+ bytes"):
        ob.load_export(m)


def test_load_model_chooses_the_backend_by_file_type(exported: Path, tmp_path: Path) -> None:
    assert load_model(exported).backend.name == "onnx"
    assert load_model(exported.with_suffix(".pt")).backend.name == "torch"
    with pytest.raises(CheckpointError, match=r"one graph of an ONNX export.*tiny\.json"):
        load_model(ob.graph_path(exported, "encoder"))
    (tmp_path / "x.json").write_bytes(b"PK\x03\x04 a zip, not a manifest")
    with pytest.raises(CheckpointError, match="not a JSON manifest"):
        load_model(tmp_path / "x.json")
    with pytest.raises(InvalidArgumentError, match="no torch network"):
        _ = load_model(exported).network


# -- without torch ---------------------------------------------------------------------------

NO_TORCH = """
import sys
sys.modules["torch"] = None  # `import torch` raises ImportError
"""


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", NO_TORCH + code], capture_output=True, text=True, timeout=300
    )


def test_translation_and_planning_without_torch(exported: Path) -> None:
    code = f"""
import json
import apmdp.lang.translator
from apmdp.lang import load_model, translate
from apmdp.errors import MissingDependencyError
t = translate("go to the red room, then landmark 1")
print("FORMULA", t.formula)
print("TINY", load_model({str(exported)!r}).translate("go to the blue room").referents)
try:
    load_model({str(exported.with_suffix(".pt"))!r})
except MissingDependencyError as e:
    print("ERR", e)
from apmdp.cli import main
rc = main(["plan", "go to the red room", "--world", "e1", "--json"])
print("RC", rc)
print("TORCH", sys.modules["torch"])
"""
    out = _run(code)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any(line.startswith("FORMULA ") and "red_room" in line for line in lines), out.stdout
    assert "TINY ('blue_room',)" in lines
    err = next(line for line in lines if line.startswith("ERR "))
    assert "pip install 'apmdp[train]'" in err and "tiny.pt" in err
    assert "RC 0" in lines and "TORCH None" in lines
    doc = json.loads(out.stdout[out.stdout.index("{") : out.stdout.rindex("}") + 1])
    assert doc["status"] == "solved" and doc["formula"] == "F red_room"


def test_missing_onnxruntime_names_the_extra() -> None:
    code = """
sys.modules["onnxruntime"] = None
from apmdp.errors import MissingDependencyError
from apmdp.lang import translate
try:
    translate("go to the red room")
except MissingDependencyError as e:
    print("ERR", e)
"""
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert "ERR" in out.stdout and "pip install 'apmdp[lang]'" in out.stdout, out.stdout


# -- one translation time --------------------------------------------------------------------


def test_plan_reports_model_loading_and_translation_separately(capsys) -> None:
    assert main(["plan", "go to the red room", "--world", "e1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    secs = doc["stats"]["seconds"]
    assert list(secs)[:3] == ["load_model", "translate", "automaton"]
    assert doc["translation"]["seconds"] == secs["load_model"] + secs["translate"]
    assert secs["total"] >= secs["load_model"] + secs["translate"] + secs["automaton"]
    assert main(["plan", "go to the red room", "--world", "e1"]) == 0
    text = capsys.readouterr().out
    stats = next(line for line in text.splitlines() if line.startswith("stats"))
    assert "(load_model " in stats and ", translate " in stats and ", automaton " in stats
    grounding = next(line for line in text.splitlines() if line.startswith("grounding"))
    assert "ms" not in grounding  # one place for the times: the stats line
    assert main(["plan", "--ltl", "F red_room", "--world", "e1", "--json"]) == 0
    secs = json.loads(capsys.readouterr().out)["stats"]["seconds"]
    assert "load_model" not in secs and "translate" not in secs and "automaton" in secs
