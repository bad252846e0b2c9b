"""Export a trained model to ONNX, for inference on ONNX Runtime without torch.

``apmdp lang export --model M.pt [--out DIR_OR_MANIFEST]`` (or :func:`export_checkpoint`)
writes the three files of :mod:`apmdp.lang.onnx_backend`: ``NAME.json`` (the manifest),
``NAME.encoder.onnx`` and ``NAME.decoder.onnx``, by ``torch.onnx.export`` (the
``torch.export``-based exporter, opset :data:`~apmdp.lang.onnx_backend.OPSET`, batch size and
source length dynamic, weights inside the graphs). The shipped default is rebuilt from its
checkpoint with::

    apmdp lang export --model python/apmdp/lang/data/default.pt

The encoder's graph computes the packed bidirectional GRU of
:meth:`apmdp.lang.model.Seq2Seq.encode` without packing (packing sorts the batch, which the
exporter cannot follow): the forward direction runs over the padded batch and is read at
each command's last token; the backward direction runs over each command reversed within
its own length. That is the same function (outputs equal up to float rounding, about
1e-7), and every export is verified against the torch network before it is written.

The export is deterministic: the same checkpoint and the same torch and onnxscript
versions give the same bytes. The graphs are written first and the manifest last, each
atomically, so an interrupted export leaves either the previous manifest (whose digests
then refuse the new graphs, a clear error) or the new one.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import json
import logging
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from apmdp._fileio import atomic_write_bytes
from apmdp._messages import quote
from apmdp.errors import CheckpointError, InvalidArgumentError, MissingDependencyError
from apmdp.lang.model import Seq2Seq
from apmdp.lang.onnx_backend import (
    FORMAT,
    GRAPHS,
    OPSET,
    VERSION,
    graph_path,
    load_export,
    manifest_digest,
)
from apmdp.lang.tokens import SPECIALS
from apmdp.lang.torch_backend import TorchBackend
from apmdp.lang.translator import Translator

__all__ = ["TOLERANCE", "export_checkpoint", "export_onnx", "manifest_path"]

#: The largest difference allowed between the export's and the network's outputs on the
#: verification batch (float32 rounding is about 1e-7 here).
TOLERANCE = 1e-4


class _Encoder(nn.Module):
    """:meth:`Seq2Seq.encode` without packed sequences (see the module docstring)."""

    def __init__(self, net: Seq2Seq) -> None:
        super().__init__()
        self.net = net
        self.forward_gru = self._direction(net, "")
        self.backward_gru = self._direction(net, "_reverse") if net.config.bidirectional else None

    @staticmethod
    def _direction(net: Seq2Seq, suffix: str) -> nn.GRU:
        cfg = net.config
        gru = nn.GRU(cfg.embedding, cfg.hidden, batch_first=True)
        for name in ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"):
            setattr(gru, name, getattr(net.encoder, name + suffix))
        return gru

    def forward(
        self, src: torch.Tensor, lengths: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        net = self.net
        emb = net.src_embed(src)
        t = torch.arange(src.shape[1], dtype=lengths.dtype).unsqueeze(0)
        length = lengths.unsqueeze(1)
        valid = t < length
        last = (lengths - 1).view(-1, 1, 1)

        def at_last(x: torch.Tensor) -> torch.Tensor:
            return x.gather(1, last.expand(-1, 1, x.shape[2])).squeeze(1)

        out, _ = self.forward_gru(emb)
        final = at_last(out)
        if self.backward_gru is not None:
            # position t of the reversed command is position length-1-t (padding stays)
            index = torch.where(valid, length - 1 - t, t).unsqueeze(-1)
            reversed_out, _ = self.backward_gru(emb.gather(1, index.expand(-1, -1, emb.shape[2])))
            backward = reversed_out.gather(1, index.expand(-1, -1, reversed_out.shape[2]))
            out = torch.cat([out, backward], dim=-1)
            final = torch.cat([final, at_last(reversed_out)], dim=-1)
        out = out * valid.unsqueeze(-1).to(out.dtype)
        return out, net.att_enc(out), torch.tanh(net.bridge(final))


class _Step(nn.Module):
    """One decoder step with its attention (:meth:`Seq2Seq._step`)."""

    def __init__(self, net: Seq2Seq) -> None:
        super().__init__()
        self.net = net

    def forward(
        self,
        prev: torch.Tensor,
        state: torch.Tensor,
        enc: torch.Tensor,
        keys: torch.Tensor,
        mask: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net._step(prev, state, enc, keys, mask)


def _require_exporter() -> None:
    """The exporter's own dependencies (``onnx``, ``onnxscript``), or how to install them."""
    missing = [m for m in ("onnx", "onnxscript") if importlib.util.find_spec(m) is None]
    if missing:
        raise MissingDependencyError(
            f"exporting a model to ONNX needs {' and '.join(missing)}, which "
            f"{'is' if len(missing) == 1 else 'are'} not installed; install them with "
            "`pip install 'apmdp[train]'`"
        )


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence the exporter's notes (missing torchvision ops, deprecations) while it runs."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def _graph_bytes(
    module: nn.Module,
    args: tuple[torch.Tensor, ...],
    inputs: list[str],
    outputs: list[str],
    dynamic: dict[str, dict[int, Any]],
) -> bytes:
    with _quiet():
        program = torch.onnx.export(
            module,
            args,
            dynamo=True,
            opset_version=OPSET,
            input_names=inputs,
            output_names=outputs,
            dynamic_shapes=dynamic,
            external_data=False,
            optimize=True,
            verbose=False,
        )
    if program is None:  # pragma: no cover - only without dynamo
        raise CheckpointError("torch.onnx.export returned no program")
    return bytes(program.model_proto.SerializeToString())


def manifest_path(out: str | os.PathLike[str] | None, default_stem: str, near: Path) -> Path:
    """Where an export's manifest goes.

    Args:
        out: a ``.json`` manifest path, or a folder (existing, or written with a trailing
            ``/``) that gets ``<default_stem>.json``; None for ``<default_stem>.json`` in
            ``near``.
        default_stem: the export's name when ``out`` is a folder or None.
        near: the folder used when ``out`` is None.

    Returns:
        The manifest's path (the graphs go beside it).

    Raises:
        InvalidArgumentError: ``out`` is neither a folder nor a ``.json`` path.
    """
    if out is None:
        return near / f"{default_stem}.json"
    text = os.fspath(out)
    p = Path(text)
    if p.is_dir() or text.endswith(("/", os.sep)):
        return p / f"{default_stem}.json"
    if p.suffix != ".json":
        raise InvalidArgumentError(
            f"the export's destination {quote(text)} must be a folder or a manifest NAME.json "
            "(the graphs NAME.encoder.onnx and NAME.decoder.onnx go beside it)"
        )
    return p


def _verify(translator: Translator, exported: Translator) -> None:
    """The export computes what the network computes (on a fixed random batch)."""
    rng = np.random.default_rng(0)
    batch, width = 5, min(9, translator.config.max_source_len)
    lengths = np.array([width, 1, *rng.integers(1, width + 1, batch - 2)], dtype=np.int64)
    src = rng.integers(1, len(translator.source_vocab), (batch, width)).astype(np.int64)
    src[np.arange(width)[None, :] >= lengths[:, None]] = 0
    prev = rng.integers(1, len(translator.target_vocab), batch).astype(np.int64)
    worst = 0.0
    torch_backend = TorchBackend(translator.network)
    results = []
    for backend in (torch_backend, exported.backend):
        enc, keys, state = backend.encode(src, lengths)
        logits, nxt = backend.step(prev, state, enc, keys, src != 0)
        results.append((enc, keys, state, logits, nxt))
    for a, b in zip(*results, strict=True):
        worst = max(worst, float(np.abs(a - b).max()))
    if not worst <= TOLERANCE:
        raise CheckpointError(
            f"the ONNX export differs from the torch network by {worst:.3g} "
            f"(tolerance {TOLERANCE}); it was not written"
        )


def export_onnx(
    translator: Translator,
    out: str | os.PathLike[str],
    *,
    verify: bool = True,
) -> Path:
    """Export a model (on the torch backend) as an ONNX encoder, decoder step and manifest.

    Args:
        translator: the model, e.g. from :func:`apmdp.lang.checkpoint.load_checkpoint` or
            :func:`apmdp.lang.train.train`.
        out: the manifest ``NAME.json``, or a folder (``model.json`` in it).
        verify: load the export and compare its outputs with the network's before keeping
            it (on a mismatch nothing is left written).

    Returns:
        The manifest's path.

    Raises:
        CheckpointError: the export does not reproduce the network.
        InvalidArgumentError: ``out`` is neither a folder nor a ``.json`` path, or the model
            has no torch network.
        MissingDependencyError: onnx, onnxscript or onnxruntime is not installed.
        OutputFileError: a file cannot be written there.
    """
    _require_exporter()
    manifest_file = manifest_path(out, "model", Path("."))
    net = translator.network
    was_training = net.training
    net.eval()
    try:
        graphs = _export_graphs(net)
    finally:
        net.train(was_training)
    origin = translator.origin
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "config": translator.config.to_dict(),
        "source_vocab": translator.source_vocab.itos[len(SPECIALS) :],
        "target_vocab": translator.target_vocab.itos[len(SPECIALS) :],
        "meta": json.loads(json.dumps(translator.meta)),
        "export": {
            "opset": OPSET,
            "torch": torch.__version__,
            "parameters": translator.parameter_count(),
            "checkpoint": Path(origin["path"]).name if origin.get("kind") == "checkpoint" else "",
            "checkpoint_digest": origin.get("digest", "") if origin.get("kind") else "",
        },
        "graphs": {
            g: {
                "file": graph_path(manifest_file, g).name,
                "bytes": len(data),
                "sha256": hashlib.sha256(data).hexdigest(),
            }
            for g, data in graphs.items()
        },
    }
    manifest["digest"] = manifest_digest(manifest)
    text = json.dumps(manifest, indent=1, sort_keys=True, ensure_ascii=True) + "\n"
    if verify:
        _check_in_memory(translator, manifest_file, graphs, text)
    for g in GRAPHS:
        atomic_write_bytes(graph_path(manifest_file, g), graphs[g])
    atomic_write_bytes(manifest_file, text.encode("ascii"))
    return manifest_file


def _check_in_memory(
    translator: Translator, manifest_file: Path, graphs: dict[str, bytes], text: str
) -> None:
    """Load the export from a scratch folder and verify it, before writing it for real."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="apmdp-export-") as tmp:
        scratch = Path(tmp) / manifest_file.name
        for g in GRAPHS:
            graph_path(scratch, g).write_bytes(graphs[g])
        scratch.write_text(text, encoding="ascii")
        _verify(translator, load_export(scratch))


def _export_graphs(net: Seq2Seq) -> dict[str, bytes]:
    """The encoder's and the decoder step's ONNX bytes."""
    # an example batch of two commands, one of them padded (sizes above 1, which the
    # exporter would otherwise treat as fixed)
    width = min(3, net.config.max_source_len)
    top = net.src_embed.num_embeddings - 1
    rows = [[min(4 + k, top) for k in range(width)] for _ in range(2)]
    if width > 1:
        rows[1][-1] = 0
    src = torch.tensor(rows, dtype=torch.long)
    lengths = (src != 0).sum(1)
    batch = torch.export.Dim("batch", min=1)
    source = torch.export.Dim("source", min=1)
    encoder = _graph_bytes(
        _Encoder(net).eval(),
        (src, lengths),
        ["src", "lengths"],
        ["enc", "keys", "state"],
        {"src": {0: batch, 1: source}, "lengths": {0: batch}},
    )
    with torch.no_grad():
        enc, keys, state = net.encode(src, lengths)
    prev = torch.full((src.shape[0],), 2, dtype=torch.long)
    decoder = _graph_bytes(
        _Step(net).eval(),
        (prev, state, enc, keys, src != 0),
        ["prev", "state", "enc", "keys", "mask"],
        ["logits", "next_state"],
        {
            "prev": {0: batch},
            "state": {0: batch},
            "enc": {0: batch, 1: source},
            "keys": {0: batch, 1: source},
            "mask": {0: batch, 1: source},
        },
    )
    return {"encoder": encoder, "decoder": decoder}


def export_checkpoint(
    model: str | os.PathLike[str], out: str | os.PathLike[str] | None = None
) -> Path:
    """Export a ``.pt`` checkpoint (``apmdp lang export``).

    Args:
        model: the checkpoint.
        out: the manifest ``NAME.json`` or a folder; None for ``<checkpoint stem>.json``
            beside the checkpoint (``default.pt`` -> ``default.json``,
            ``default.encoder.onnx``, ``default.decoder.onnx``).

    Returns:
        The manifest's path.

    Raises:
        CheckpointError: the checkpoint is bad, or the export does not reproduce it.
        InvalidArgumentError: ``out`` is neither a folder nor a ``.json`` path.
    """
    from apmdp.lang.checkpoint import load_checkpoint

    p = Path(model)
    translator = load_checkpoint(p)
    return export_onnx(translator, manifest_path(out, p.stem, p.parent))
