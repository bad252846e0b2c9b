"""Language grounding: English commands to LTL formulas.

``import apmdp.lang`` needs only numpy; training and translation import torch when first
used (``pip install apmdp[lang]``). The shipped default model (``data/default.pt``) is trained
only on the project's synthetic grammar (:mod:`apmdp.lang.synthetic`) and is rebuilt by
``apmdp lang train --synthetic --out python/apmdp/lang/data/default.pt``.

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

#: The shipped model, trained on the synthetic grammar only.
DEFAULT_MODEL = Path(__file__).resolve().parent / "data" / "default.pt"
#: The shipped model's recipe: ``apmdp lang train --synthetic --preset sketch --seed 0`` on
#: this many synthetic pairs (the defaults of ``apmdp lang train``).
SHIPPED_PAIRS = 60000


@lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int) -> Translator:
    from apmdp.lang._torch import require_torch

    require_torch()
    from apmdp.lang.checkpoint import load_checkpoint

    return load_checkpoint(path)


def load_model(path: str | os.PathLike[str] | None = None) -> Translator:
    """Load a model checkpoint (cached while the file is unchanged).

    Args:
        path: the checkpoint; None for the shipped default model.

    Returns:
        The model.

    Raises:
        CheckpointError: the file is missing, corrupt, incompatible or tampered with.
        MissingDependencyError: torch is not installed.
    """
    from apmdp.errors import CheckpointError

    p = Path(DEFAULT_MODEL if path is None else path).resolve()
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as exc:
        raise CheckpointError(f"cannot read checkpoint {str(p)!r}: {exc.strerror}") from exc
    return _load(str(p), mtime)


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
        MissingDependencyError: torch is not installed.
    """
    if model is None or isinstance(model, str | os.PathLike):
        translator = load_model(model)
    else:
        translator = model
    return translator.translate(sentence, propositions=propositions)
