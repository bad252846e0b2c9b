"""Model checkpoints: written atomically, loaded without running code, checked end to end.

A checkpoint is a ``torch.save`` of plain data only (dicts, lists, strings, numbers and
tensors): format tag and version, model config, vocabularies, provenance, state dict, and a
SHA-256 digest over all of it. Loading uses ``torch.load(..., weights_only=True)``, which
refuses any pickled object that is not plain data, so a malicious file cannot run code;
then every field is validated and the digest recomputed, so a truncated, edited or
incompatible file is a :class:`~apmdp.errors.CheckpointError`, never a crash.

What the digest guards against: accidental damage (a truncated download, a corrupted
disk, a file edited by hand or by a tool that did not recompute it). It is a plain,
unkeyed SHA-256, so it is *not* a signature: anyone who edits a checkpoint can recompute
it, and such a file loads. Safety against a hostile file comes from the rest:
``weights_only=True`` (no code runs), the type checks of every field, and the size checks
of :mod:`apmdp.limits` (vocabularies of at most :data:`~apmdp.limits.VOCAB_WORDS` words,
weights no larger than the file limit and exactly the shapes the config implies, checked
on the meta device before the network is built). Load checkpoints you trust for what
they translate; an untrusted one can at worst be a bad translator, which ``apmdp plan``
shows back in plain words before anything is flown.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import torch

from apmdp import limits
from apmdp._fileio import atomic_write_bytes, read_bytes_limited
from apmdp.errors import CheckpointError
from apmdp.lang.model import ModelConfig, Seq2Seq
from apmdp.lang.tokens import SPECIALS, Vocab
from apmdp.lang.translator import Translator

__all__ = ["FORMAT", "MAX_CHECKPOINT_BYTES", "VERSION", "load_checkpoint", "save_checkpoint"]

FORMAT = "apmdp.lang.seq2seq"
VERSION = 1
MAX_CHECKPOINT_BYTES = limits.CHECKPOINT_FILE_BYTES
_KEYS = {
    "format",
    "version",
    "config",
    "source_vocab",
    "target_vocab",
    "meta",
    "state_dict",
    "digest",
}


def _digest(payload: dict[str, Any]) -> str:
    h = hashlib.sha256()
    header = {
        k: payload[k]
        for k in ("format", "version", "config", "source_vocab", "target_vocab", "meta")
    }
    h.update(json.dumps(header, sort_keys=True, separators=(",", ":")).encode("utf-8"))
    for name in sorted(payload["state_dict"]):
        tensor = payload["state_dict"][name].detach().cpu().contiguous()
        h.update(f"\0{name}\0{tensor.dtype}\0{tuple(tensor.shape)}\0".encode())
        h.update(tensor.numpy().tobytes())
    return h.hexdigest()


def _json_safe(meta: dict[str, Any]) -> dict[str, Any]:
    try:
        return json.loads(json.dumps(meta))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint metadata is not plain data: {exc}") from exc


def save_checkpoint(path: str | os.PathLike[str], translator: Translator) -> None:
    """Save a model atomically (temporary file in the same folder, then rename).

    Args:
        path: the destination file.
        translator: the model.
    """
    payload: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "config": translator.config.to_dict(),
        "source_vocab": translator.source_vocab.itos[len(SPECIALS) :],
        "target_vocab": translator.target_vocab.itos[len(SPECIALS) :],
        "meta": _json_safe(translator.meta),
        "state_dict": {
            k: v.detach().cpu().clone() for k, v in translator.network.state_dict().items()
        },
    }
    payload["digest"] = _digest(payload)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _string_list(value: object, what: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
        raise CheckpointError(f"checkpoint field {what!r} is not a list of strings")
    return value


def _check_tensor_sizes(p: Path, state: dict[str, torch.Tensor]) -> None:
    """Refuse weights that claim more elements than the file holds, before reading them.

    Every tensor must be dense and backed by its own storage (a stride-0 view of one
    element could claim 10^9), and all of them together at most the file size limit.
    """
    total = 0
    for name, tensor in state.items():
        nbytes = tensor.numel() * tensor.element_size()
        if tensor.layout != torch.strided or tensor.untyped_storage().nbytes() < nbytes:
            raise CheckpointError(
                f"{str(p)!r}: weight {name!r} of shape {tuple(tensor.shape)} is not a dense "
                "tensor backed by its own data"
            )
        total += nbytes
    limits.check_size(
        f"checkpoint {str(p)!r}: the weights",
        total,
        limit=MAX_CHECKPOINT_BYTES,
        unit=" bytes",
        error=CheckpointError,
    )


def load_checkpoint(path: str | os.PathLike[str]) -> Translator:
    """Load a model saved by :func:`save_checkpoint`.

    Args:
        path: the checkpoint file.

    Returns:
        The model, in evaluation mode.

    Raises:
        CheckpointError: the file is missing, too large, not a checkpoint, corrupt, of another
            format or version, tampered with (digest mismatch), or its weights do not fit its
            config.
    """
    p = Path(path)
    data = read_bytes_limited(p, MAX_CHECKPOINT_BYTES, what="checkpoint", error=CheckpointError)
    try:
        payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"{str(p)!r} is not a loadable apmdp checkpoint ({type(exc).__name__}: {first[:200]})"
        ) from exc
    if not isinstance(payload, dict) or set(payload) != _KEYS:
        keys = sorted(payload) if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f"{str(p)!r} is not an apmdp checkpoint (found {keys})")
    if payload["format"] != FORMAT:
        raise CheckpointError(f"{str(p)!r} has format {payload['format']!r}, expected {FORMAT!r}")
    if payload["version"] != VERSION:
        raise CheckpointError(
            f"{str(p)!r} has checkpoint version {payload['version']!r}; this apmdp reads {VERSION}"
        )
    config = ModelConfig.from_dict(payload["config"])
    src = _string_list(payload["source_vocab"], "source_vocab")
    tgt = _string_list(payload["target_vocab"], "target_vocab")
    for what, words in (("source_vocab", src), ("target_vocab", tgt)):
        limits.check_size(
            f"checkpoint {str(p)!r}: {what}",
            len(words),
            limit=limits.VOCAB_WORDS,
            unit=" words",
            error=CheckpointError,
        )
    state = payload["state_dict"]
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise CheckpointError(f"{str(p)!r}: state_dict is not a mapping of names to tensors")
    _check_tensor_sizes(p, state)
    if not isinstance(payload["meta"], dict) or not isinstance(payload["digest"], str):
        raise CheckpointError(f"{str(p)!r}: meta or digest has the wrong type")
    try:
        digest = _digest(payload)
    except (TypeError, ValueError, RecursionError) as exc:
        raise CheckpointError(
            f"{str(p)!r}: its metadata is not plain JSON data ({type(exc).__name__})"
        ) from None
    if digest != payload["digest"]:
        raise CheckpointError(
            f"{str(p)!r} fails its integrity check (SHA-256 digest mismatch): "
            "the file was corrupted, truncated or edited after it was saved"
        )
    source_vocab, target_vocab = Vocab(src), Vocab(tgt)
    # The network's shapes, from its config and vocabularies, on the meta device (nothing
    # allocated): weights that do not fit are refused before the network is built.
    with torch.device("meta"):
        expected = Seq2Seq(config, len(source_vocab), len(target_vocab)).state_dict()
    if set(expected) != set(state):
        missing, extra = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
        raise CheckpointError(
            f"{str(p)!r} does not fit its config: missing {missing[:5]}, unexpected {extra[:5]}"
        )
    for name, tensor in expected.items():
        if tuple(state[name].shape) != tuple(tensor.shape) or state[name].dtype != tensor.dtype:
            raise CheckpointError(
                f"{str(p)!r}: weight {name!r} has shape {tuple(state[name].shape)} "
                f"{state[name].dtype}, the config needs {tuple(tensor.shape)} {tensor.dtype}"
            )
    network = Seq2Seq(config, len(source_vocab), len(target_vocab))
    network.load_state_dict(state, strict=True)
    network.eval()
    translator = Translator(config, source_vocab, target_vocab, network, meta=payload["meta"])
    translator.origin = {"kind": "checkpoint", "path": str(p), "digest": payload["digest"]}
    return translator
