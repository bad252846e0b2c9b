"""A model's architecture and input/output treatment, as stored with it (no torch needed).

:class:`ModelConfig` travels in every checkpoint (``.pt``) and every ONNX export (its
manifest), and is validated field by field when either is loaded.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from apmdp.errors import CheckpointError

__all__ = ["ModelConfig"]


@dataclass(frozen=True)
class ModelConfig:
    """Architecture and input/output treatment of a model (stored in checkpoints).

    Attributes:
        lifted: the model reads lifted commands and writes lifted formulas.
        embedding: embedding size (source and target).
        hidden: GRU hidden size.
        bidirectional: bidirectional encoder.
        dropout: dropout on embeddings and decoder outputs.
        reverse_source: feed the source tokens reversed (the reference's choice).
        constrained: mask decoding by the LTL grammar (and the allowed referents).
        max_source_len: the longest command (in tokens) the model reads; a longer one is
            refused with a :class:`~apmdp.errors.TranslationError`, never truncated.
        max_target_len: decoding stops after this many tokens (end token included).
        target: what the decoder writes: ``"ltl"`` (formula tokens) or ``"sketch"`` (a
            task sketch, :mod:`apmdp.lang.sketch`, composed into LTL by rule).
        coverage: decoding cannot end before every placeholder of the command is used (a
            place is never dropped); lifted models only.
    """

    lifted: bool = True
    embedding: int = 64
    hidden: int = 128
    bidirectional: bool = True
    dropout: float = 0.2
    reverse_source: bool = False
    constrained: bool = True
    max_source_len: int = 64
    max_target_len: int = 32
    target: str = "ltl"
    coverage: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The config as a plain dict (for checkpoints)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: object) -> ModelConfig:
        """Rebuild a config from a checkpoint's dict, checking every field's type.

        Args:
            data: the stored dict.

        Returns:
            The config.

        Raises:
            CheckpointError: a field is missing, unknown or of the wrong type.
        """
        if not isinstance(data, dict):
            raise CheckpointError(f"model config is a {type(data).__name__}, not a dict")
        known = {f.name: f for f in fields(cls)}
        data = {**{k: v for k, v in _ADDED_FIELDS.items() if k not in data}, **data}
        unknown = set(data) - set(known)
        if unknown:
            raise CheckpointError(f"model config has unknown fields {sorted(unknown)}")
        kwargs: dict[str, Any] = {}
        defaults = cls()
        for name in known:
            if name not in data:
                raise CheckpointError(f"model config lacks field {name!r}")
            value = data[name]
            expected = type(getattr(defaults, name))
            if expected is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if type(value) is not expected:
                raise CheckpointError(
                    f"model config field {name!r} is {value!r}, expected {expected.__name__}"
                )
            kwargs[name] = value
        cfg = cls(**kwargs)
        if not (0 < cfg.embedding <= 4096 and 0 < cfg.hidden <= 4096):
            raise CheckpointError(f"model config sizes out of range: {cfg}")
        if not (0 < cfg.max_source_len <= 4096 and 2 < cfg.max_target_len <= 4096):
            raise CheckpointError(f"model config lengths out of range: {cfg}")
        if cfg.target not in ("ltl", "sketch"):
            raise CheckpointError(f"model config target {cfg.target!r} is not 'ltl' or 'sketch'")
        if not 0.0 <= cfg.dropout < 1.0:
            raise CheckpointError(f"model config dropout {cfg.dropout} not in [0, 1)")
        return cfg


#: Fields added after version 1 checkpoints were first written, with the value that keeps
#: an older checkpoint's behaviour.
_ADDED_FIELDS: dict[str, object] = {"target": "ltl", "coverage": False}
