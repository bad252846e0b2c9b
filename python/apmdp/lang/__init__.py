"""Language grounding: English commands to LTL formulas.

``import apmdp.lang`` needs only numpy. Translating with the shipped model needs ONNX
Runtime (``pip install 'apmdp[lang]'``): it ships as an ONNX export (``data/default.json``
with ``data/default.encoder.onnx`` and ``data/default.decoder.onnx``). Training, export and
``.pt`` checkpoints need torch (``pip install 'apmdp[train]'``). The shipped model is
trained only on the project's synthetic grammar (:mod:`apmdp.lang.synthetic`) and is
rebuilt by ``apmdp lang train --synthetic --out python/apmdp/lang/data/default.pt``, then
``apmdp lang export --model python/apmdp/lang/data/default.pt`` (the checkpoint stays in
the repository; the wheel ships the export).

Example:
    >>> from apmdp.lang import translate
    >>> str(translate("go to the red room, then landmark 1"))  # doctest: +SKIP
    'F ( red_room & F ( landmark_1 ) )'
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from apmdp.lang.corpus import (
    Pair,
    intent_gold,
    normalize_formula,
    read_corpus,
    read_pairs,
    write_pairs,
)
from apmdp.lang.lifting import CORPUS_PROPOSITIONS, Lexicon, ground, lift_formula

if TYPE_CHECKING:
    from apmdp.lang.translator import Translation, Translator

__all__ = [
    "CORPUS_PROPOSITIONS",
    "DEFAULT_CHECKPOINT",
    "DEFAULT_MODEL",
    "SHIPPED_PAIRS",
    "Lexicon",
    "Pair",
    "ground",
    "intent_gold",
    "lift_formula",
    "load_model",
    "normalize_formula",
    "read_corpus",
    "read_pairs",
    "translate",
    "write_pairs",
]

#: The shipped model (its ONNX export's manifest), trained on the synthetic grammar only.
DEFAULT_MODEL = Path(__file__).resolve().parent / "data" / "default.json"
#: The checkpoint the shipped model is exported from (in the repository, not in the wheel).
DEFAULT_CHECKPOINT = DEFAULT_MODEL.with_name("default.pt")
#: The shipped model's recipe: ``apmdp lang train --synthetic --preset sketch --seed 0`` on
#: this many synthetic pairs (the defaults of ``apmdp lang train``).
SHIPPED_PAIRS = 60000


@lru_cache(maxsize=4)
def _load(path: str, stamp: tuple[int, ...]) -> Translator:
    if path.endswith(".json"):
        from apmdp.lang.onnx_backend import load_export

        return load_export(path)
    from apmdp.lang._torch import require_torch

    require_torch(f"loading the checkpoint {path!r}")
    from apmdp.lang.checkpoint import load_checkpoint

    return load_checkpoint(path)


def load_model(path: str | os.PathLike[str] | None = None) -> Translator:
    """Load a model (cached while its files are unchanged).

    The file type chooses the backend: an ONNX export's manifest (``NAME.json``, the
    shipped default) runs on ONNX Runtime; any other file is a ``.pt`` checkpoint, loaded
    with torch (corpus-trained models, models being developed).

    Args:
        path: the export's manifest or the checkpoint; None for the shipped default model.

    Returns:
        The model.

    Raises:
        CheckpointError: a file is missing, corrupt, incompatible or tampered with, or an
            ``.onnx`` graph was given instead of its export's manifest.
        MissingDependencyError: onnxruntime (for an export) or torch (for a checkpoint)
            is not installed; the message names the extra to install.
    """
    from apmdp._messages import quote
    from apmdp.errors import CheckpointError

    p = Path(DEFAULT_MODEL if path is None else path).resolve()
    if p.suffix == ".onnx":
        stem = p.name.removesuffix(".onnx").removesuffix(".encoder").removesuffix(".decoder")
        raise CheckpointError(
            f"{quote(p)} is one graph of an ONNX export; load the export's manifest "
            f"{quote(p.with_name(stem + '.json'))}"
        )
    files = [p]
    if p.suffix == ".json":
        from apmdp.lang.onnx_backend import GRAPHS, graph_path

        files += [graph_path(p, g) for g in GRAPHS]
    stamp: list[int] = []
    for f in files:
        try:
            st = f.stat()
        except OSError as exc:
            if f is not p:  # a missing graph: the loader says what is wrong with it
                stamp += [-1, -1, -1]
                continue
            what = "model export" if p.suffix == ".json" else "checkpoint"
            raise CheckpointError(f"cannot read {what} {quote(f)}: {exc.strerror}") from exc
        stamp += [st.st_mtime_ns, st.st_size, st.st_ino]
    return _load(str(p), tuple(stamp))


def translate(
    sentence: str,
    *,
    propositions: Iterable[str] | None = None,
    model: str | os.PathLike[str] | Translator | None = None,
) -> Translation:
    """Translate an English command to an LTL formula.

    Args:
        sentence: the command, e.g. ``"keep out of the blue room until you reach landmark 1"``.
        propositions: the world's proposition names, the only places the formula may name
            (default: the corpus' twelve).
        model: a checkpoint path or a loaded model; None for the shipped default model.

    Returns:
        The translation: ``.formula`` is the token string (Spot-compatible syntax),
        ``.parse()`` gives an :mod:`apmdp.ltl` formula, ``.referents`` the places named.

    Raises:
        TranslationError: the command is empty or names none of the propositions.
        UnknownPropositionError: a proposition name is malformed.
        CheckpointError: the model file is bad.
        MissingDependencyError: onnxruntime (or, for a ``.pt`` model, torch) is not installed.
    """
    if model is None or isinstance(model, str | os.PathLike):
        translator = load_model(model)
    else:
        translator = model
    return translator.translate(sentence, propositions=propositions)
