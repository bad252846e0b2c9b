"""The ONNX Runtime backend: an exported model, run without torch.

An export (written by :func:`apmdp.lang.export.export_onnx`, ``apmdp lang export``) is three
files side by side::

    NAME.json           the manifest: format tag and version, model config, vocabularies,
                        provenance, the export's settings, and per graph its file name,
                        size and SHA-256; then a SHA-256 digest over all of that
    NAME.encoder.onnx   the encoder: src (B, S) int64, lengths (B,) int64
                        -> enc (B, S, E), keys (B, S, H), state (B, H) float32
    NAME.decoder.onnx   one decoder step with its attention: prev (B,) int64, state (B, H),
                        enc (B, S, E), keys (B, S, H) float32, mask (B, S) bool
                        -> logits (B, V), next_state (B, H) float32

The decoding loop, with the grammar and coverage masks, stays in Python
(:func:`apmdp.lang.backend.greedy_decode`), shared with the torch backend.

The files are data, never code. Each is read with a size limit
(:data:`~apmdp.limits.CHECKPOINT_FILE_BYTES` per graph, :data:`MAX_MANIFEST_BYTES` for the
manifest) before anything is parsed; the manifest is plain JSON checked field by field
(vocabularies at most :data:`~apmdp.limits.VOCAB_WORDS` words) and against its digest;
the graph files must be plain names beside the manifest, and their sizes and digests must
match it; the graphs are loaded from those bytes (ONNX protobuf format only, so a graph
cannot pull in external data files), and their input and output names, element types and
shapes must be exactly those above, with the batch and source dimensions dynamic and the
others those the config and vocabularies imply; finally one probe step runs. A file that
fails any of these is a :class:`~apmdp.errors.CheckpointError` that names it. As for
checkpoints, the digests guard against accidents (truncation, corruption, a hand edit),
not against a hostile author, who can recompute them: such a file can at worst be a bad
translator, which ``apmdp plan`` shows back in plain words before anything is flown.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp import limits
from apmdp._fileio import read_bytes_limited
from apmdp._messages import quote
from apmdp.errors import CheckpointError, MissingDependencyError
from apmdp.lang.config import ModelConfig
from apmdp.lang.tokens import Vocab

if TYPE_CHECKING:
    from apmdp.lang.translator import Translator

__all__ = [
    "DEFAULT_THREADS",
    "FORMAT",
    "GRAPHS",
    "INSTALL_HINT",
    "MAX_MANIFEST_BYTES",
    "OPSET",
    "VERSION",
    "OnnxBackend",
    "graph_path",
    "load_export",
    "manifest_digest",
    "require_onnxruntime",
    "signature",
]

FORMAT = "apmdp.lang.onnx"
VERSION = 1
#: The ONNX opset the exports target.
OPSET = 18
#: The graphs of an export, in the order their files are written.
GRAPHS = ("encoder", "decoder")
#: Manifests larger than this are refused (two vocabularies of 100,000 words fit).
MAX_MANIFEST_BYTES = 16 * limits.MiB
#: ONNX Runtime's intra-op threads per session (one command at a time: 1 is fastest).
DEFAULT_THREADS = 1
#: How to install ONNX Runtime.
INSTALL_HINT = "pip install 'apmdp[lang]'"
_KEYS = {
    "format",
    "version",
    "config",
    "source_vocab",
    "target_vocab",
    "meta",
    "export",
    "graphs",
    "digest",
}
_ELEMENT = {"int64": "tensor(int64)", "float": "tensor(float)", "bool": "tensor(bool)"}

#: A tensor of a graph's signature: name, ONNX element type, dims (a str is a dynamic
#: dimension's name, an int a fixed size).
Tensor = tuple[str, str, tuple[str | int, ...]]


def require_onnxruntime(what: str = "translating with the language model") -> ModuleType:
    """Import ONNX Runtime, or explain how to install it.

    Args:
        what: what needs it, for the message.

    Returns:
        The ``onnxruntime`` module.

    Raises:
        MissingDependencyError: onnxruntime is not installed.
    """
    try:
        return importlib.import_module("onnxruntime")
    except ImportError as exc:
        raise MissingDependencyError(
            f"{what} needs ONNX Runtime, which is not installed ({exc}); "
            f"install it with `{INSTALL_HINT}`"
        ) from exc


def graph_path(manifest: str | os.PathLike[str], graph: str) -> Path:
    """The file of one graph of an export: ``NAME.json`` -> ``NAME.<graph>.onnx`` beside it.

    Args:
        manifest: the manifest's path.
        graph: ``"encoder"`` or ``"decoder"``.

    Returns:
        The path.
    """
    p = Path(manifest)
    return p.with_name(f"{p.stem}.{graph}.onnx")


def manifest_digest(manifest: dict[str, Any]) -> str:
    """The SHA-256 of a manifest's content (every field but ``digest``, canonical JSON).

    Args:
        manifest: the manifest.

    Returns:
        The hex digest.
    """
    body = {k: v for k, v in manifest.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def signature(
    config: ModelConfig, target_size: int
) -> dict[str, tuple[tuple[Tensor, ...], tuple[Tensor, ...]]]:
    """The inputs and outputs each graph of an export must have.

    Args:
        config: the model's config.
        target_size: the target vocabulary's size (specials included).

    Returns:
        Per graph, its inputs and its outputs.
    """
    h = config.hidden
    e = h * (2 if config.bidirectional else 1)
    i64, f32, b = _ELEMENT["int64"], _ELEMENT["float"], _ELEMENT["bool"]
    return {
        "encoder": (
            (("src", i64, ("batch", "source")), ("lengths", i64, ("batch",))),
            (
                ("enc", f32, ("batch", "source", e)),
                ("keys", f32, ("batch", "source", h)),
                ("state", f32, ("batch", h)),
            ),
        ),
        "decoder": (
            (
                ("prev", i64, ("batch",)),
                ("state", f32, ("batch", h)),
                ("enc", f32, ("batch", "source", e)),
                ("keys", f32, ("batch", "source", h)),
                ("mask", b, ("batch", "source")),
            ),
            (("logits", f32, ("batch", target_size)), ("next_state", f32, ("batch", h))),
        ),
    }


def _check_signature(session: Any, file: Path, graph: str, want: tuple[Any, Any]) -> None:
    """Refuse a session whose inputs or outputs are not exactly ``want``."""
    for kind, got, expected in (
        ("inputs", session.get_inputs(), want[0]),
        ("outputs", session.get_outputs(), want[1]),
    ):
        names = [a.name for a in got]
        if names != [t[0] for t in expected]:
            raise CheckpointError(
                f"{quote(file)} is not an apmdp {graph} graph: its {kind} are {names[:8]}, "
                f"expected {[t[0] for t in expected]}"
            )
        for arg, (name, element, dims) in zip(got, expected, strict=True):
            shape = list(arg.shape) if arg.shape is not None else None
            ok = arg.type == element and shape is not None and len(shape) == len(dims)
            if ok and shape is not None:
                for d, w in zip(shape, dims, strict=True):
                    fixed = isinstance(d, int) and not isinstance(d, bool)
                    if (isinstance(w, int) and d != w) or (isinstance(w, str) and fixed):
                        ok = False
            if not ok:
                shown = ", ".join(str(d) if isinstance(d, int) else "dynamic" for d in dims)
                raise CheckpointError(
                    f"{quote(file)}: {graph} {kind[:-1]} {name!r} is {arg.type} {shape}; "
                    f"this model needs {element} [{shown}]"
                )


class OnnxBackend:
    """Two ONNX Runtime sessions (encoder; one decoder step) as a decoding backend.

    Build it with :func:`load_export`, which checks the files first.

    Args:
        encoder: the encoder's session.
        decoder: the decoder step's session.
        files: the two graph files (for messages).
        config: the model's config.
        target_size: the target vocabulary's size.
        parameters: the number of trained parameters (from the manifest).
    """

    name = "onnx"

    def __init__(
        self,
        encoder: Any,
        decoder: Any,
        *,
        files: tuple[Path, Path],
        config: ModelConfig,
        target_size: int,
        parameters: int,
    ) -> None:
        self._encoder = encoder
        self._decoder = decoder
        self.files = files
        self._hidden = config.hidden
        self._enc_dim = config.hidden * (2 if config.bidirectional else 1)
        self._target_size = target_size
        self._parameters = parameters

    def _outputs(
        self, graph: int, outputs: list[Any], shapes: list[tuple[int, ...]]
    ) -> list[np.ndarray]:
        """Check what a session returned: float32 arrays of exactly the expected shapes."""
        if len(outputs) != len(shapes) or any(
            not isinstance(a, np.ndarray) or a.dtype != np.float32 or a.shape != s
            for a, s in zip(outputs, shapes, strict=False)
        ):
            got = [getattr(a, "shape", type(a).__name__) for a in outputs]
            raise CheckpointError(
                f"{quote(self.files[graph])} returned arrays of shapes {got}, expected "
                f"float32 {shapes}"
            )
        return outputs

    def encode(
        self, src: np.ndarray, lengths: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Encode a padded batch.

        Args:
            src: (B, S) int64 source ids, padded with 0.
            lengths: (B,) int64 lengths.

        Returns:
            ``(enc, keys, state)``.

        Raises:
            CheckpointError: the graph fails or returns arrays of the wrong shapes.
        """
        b, s = src.shape
        try:
            out = self._encoder.run(None, {"src": src, "lengths": lengths})
        except Exception as exc:  # ONNX Runtime's own exception types
            raise CheckpointError(f"{quote(self.files[0])} failed to run: {_first(exc)}") from exc
        enc, keys, state = self._outputs(
            0, out, [(b, s, self._enc_dim), (b, s, self._hidden), (b, self._hidden)]
        )
        return enc, keys, state

    def step(
        self,
        prev: np.ndarray,
        state: np.ndarray,
        enc: np.ndarray,
        keys: np.ndarray,
        mask: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One decoder step with its attention.

        Args:
            prev: (B,) int64 previous token ids.
            state: (B, H) decoder state.
            enc: (B, S, E) encoder outputs.
            keys: (B, S, H) attention keys.
            mask: (B, S) bool, True at real source tokens.

        Returns:
            ``(logits, next_state)``.

        Raises:
            CheckpointError: the graph fails or returns arrays of the wrong shapes.
        """
        feed = {"prev": prev, "state": state, "enc": enc, "keys": keys, "mask": mask}
        try:
            out = self._decoder.run(None, feed)
        except Exception as exc:  # ONNX Runtime's own exception types
            raise CheckpointError(f"{quote(self.files[1])} failed to run: {_first(exc)}") from exc
        b = prev.shape[0]
        logits, nxt = self._outputs(1, out, [(b, self._target_size), (b, self._hidden)])
        return logits, nxt

    def parameter_count(self) -> int:
        """Number of trained parameters (as the export recorded it)."""
        return self._parameters


def _first(exc: BaseException) -> str:
    """The first line of an exception's message, bounded."""
    text = str(exc).strip()
    return (text.splitlines()[0] if text else type(exc).__name__)[:300]


def _read_manifest(p: Path) -> dict[str, Any]:
    data = read_bytes_limited(p, MAX_MANIFEST_BYTES, what="model manifest", error=CheckpointError)
    try:
        manifest = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise CheckpointError(
            f"{quote(p)} is not an apmdp model export (not a JSON manifest: {type(exc).__name__})"
        ) from None
    if not isinstance(manifest, dict) or set(manifest) != _KEYS:
        keys = sorted(manifest)[:10] if isinstance(manifest, dict) else type(manifest).__name__
        raise CheckpointError(f"{quote(p)} is not an apmdp model export (found {keys})")
    if manifest["format"] != FORMAT:
        raise CheckpointError(
            f"{quote(p)} has format {str(manifest['format'])[:80]!r}, expected {FORMAT!r}"
        )
    if manifest["version"] != VERSION:
        raise CheckpointError(
            f"{quote(p)} has export version {str(manifest['version'])[:40]!r}; "
            f"this apmdp reads {VERSION}"
        )
    if not isinstance(manifest["digest"], str) or manifest_digest(manifest) != manifest["digest"]:
        raise CheckpointError(
            f"{quote(p)} fails its integrity check (SHA-256 digest mismatch): the manifest "
            "was corrupted, truncated or edited after it was written"
        )
    return manifest


def _words(p: Path, manifest: dict[str, Any], field: str) -> list[str]:
    value = manifest[field]
    if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
        raise CheckpointError(f"{quote(p)}: field {field!r} is not a list of strings")
    limits.check_size(
        f"model export {quote(p)}: {field}",
        len(value),
        limit=limits.VOCAB_WORDS,
        unit=" words",
        error=CheckpointError,
    )
    return value


def _read_graph(p: Path, manifest: dict[str, Any], graph: str) -> tuple[Path, bytes]:
    """The bytes of one graph, checked against the manifest (name, size, digest)."""
    graphs = manifest["graphs"]
    entry = graphs.get(graph) if isinstance(graphs, dict) else None
    if (
        not isinstance(graphs, dict)
        or set(graphs) != set(GRAPHS)
        or not isinstance(entry, dict)
        or set(entry) != {"file", "bytes", "sha256"}
        or not isinstance(entry["file"], str)
        or not isinstance(entry["sha256"], str)
        or not isinstance(entry["bytes"], int)
    ):
        raise CheckpointError(
            f"{quote(p)}: field 'graphs' must name the files of the {' and '.join(GRAPHS)} "
            "(file, bytes, sha256)"
        )
    name = entry["file"]
    if name != graph_path(p, graph).name:
        raise CheckpointError(
            f"{quote(p)}: the {graph} graph must be the file {graph_path(p, graph).name!r} "
            f"beside the manifest, not {name[:200]!r}"
        )
    file = graph_path(p, graph)
    data = read_bytes_limited(
        file, limits.CHECKPOINT_FILE_BYTES, what=f"{graph} graph", error=CheckpointError
    )
    if len(data) != entry["bytes"]:
        raise CheckpointError(
            f"{quote(file)} is {len(data)} bytes, and its manifest {quote(p.name)} says "
            f"{entry['bytes']}: the file was truncated or replaced"
        )
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise CheckpointError(
            f"{quote(file)} fails its integrity check (SHA-256 digest mismatch with "
            f"{quote(p.name)}): the file was corrupted or replaced after the export"
        )
    return file, data


def _session(ort: ModuleType, file: Path, data: bytes, threads: int) -> Any:
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 3
    # ONNX protobuf only (no ORT flatbuffer format); loaded from bytes, a graph has no
    # folder, so ONNX Runtime refuses any external-data reference in it
    options.add_session_config_entry("session.load_model_format", "ONNX")
    try:
        return ort.InferenceSession(data, sess_options=options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # ONNX Runtime's own exception types
        raise CheckpointError(
            f"{quote(file)} is not a loadable ONNX graph ({type(exc).__name__}: {_first(exc)})"
        ) from exc


def load_export(path: str | os.PathLike[str], *, threads: int = DEFAULT_THREADS) -> Translator:
    """Load a model exported by :func:`apmdp.lang.export.export_onnx`.

    Args:
        path: the export's manifest (``NAME.json``).
        threads: ONNX Runtime intra-op threads per session.

    Returns:
        The model (an :class:`~apmdp.lang.translator.Translator` on an
        :class:`OnnxBackend`).

    Raises:
        CheckpointError: a file is missing, too large, corrupt, of another format or
            version, inconsistent with the manifest, or its graph does not have the
            signature this model needs.
        MissingDependencyError: onnxruntime is not installed.
    """
    from apmdp.lang.translator import Translator

    p = Path(path)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 256:
        raise CheckpointError(f"threads must be an int from 1 to 256, not {threads!r}")
    manifest = _read_manifest(p)
    config = ModelConfig.from_dict(manifest["config"])
    source_vocab = Vocab(_words(p, manifest, "source_vocab"))
    target_vocab = Vocab(_words(p, manifest, "target_vocab"))
    meta, export = manifest["meta"], manifest["export"]
    if not isinstance(meta, dict) or not isinstance(export, dict):
        raise CheckpointError(f"{quote(p)}: fields 'meta' and 'export' must be objects")
    parameters = export.get("parameters")
    if isinstance(parameters, bool) or not isinstance(parameters, int) or parameters < 0:
        raise CheckpointError(f"{quote(p)}: field 'export.parameters' is not a count")
    files = {g: _read_graph(p, manifest, g) for g in GRAPHS}
    ort = require_onnxruntime(f"the model export {quote(p)}")
    want = signature(config, len(target_vocab))
    sessions = []
    for g in GRAPHS:
        file, data = files[g]
        session = _session(ort, file, data, threads)
        _check_signature(session, file, g, want[g])
        sessions.append(session)
    backend = OnnxBackend(
        sessions[0],
        sessions[1],
        files=(files["encoder"][0], files["decoder"][0]),
        config=config,
        target_size=len(target_vocab),
        parameters=parameters,
    )
    # one probe step, with the largest ids of both vocabularies (an embedding smaller than
    # its vocabulary fails here, not in the middle of a translation)
    src = np.array([[len(source_vocab) - 1]], dtype=np.int64)
    enc, keys, state = backend.encode(src, np.array([1], dtype=np.int64))
    prev = np.array([len(target_vocab) - 1], dtype=np.int64)
    logits, _ = backend.step(prev, state, enc, keys, src != 0)
    if not np.isfinite(logits).all():
        raise CheckpointError(f"{quote(files['decoder'][0])} returned non-finite logits")
    translator = Translator(config, source_vocab, target_vocab, backend=backend, meta=meta)
    translator.origin = {
        "kind": "onnx",
        "path": str(p),
        "digest": manifest["digest"],
        "checkpoint_digest": str(export.get("checkpoint_digest", "")),
    }
    return translator
