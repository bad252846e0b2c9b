"""The sequence-to-sequence network: GRU encoder, GRU decoder with additive attention.

One architecture serves both the paper's baseline (embeddings 50, hidden 256, one
unidirectional layer, reversed source) and the lifted model (a small bidirectional encoder
over lifted commands). Decoding is greedy, optionally masked by :class:`FormulaGrammar`.

This module imports torch; import it only through :func:`apmdp.lang._torch.require_torch`.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import torch
from torch import nn

from apmdp.errors import CheckpointError
from apmdp.lang.grammar import FormulaGrammar
from apmdp.lang.sketch import SketchGrammar

__all__ = ["ModelConfig", "Seq2Seq"]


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


class Seq2Seq(nn.Module):
    """GRU encoder-decoder with additive (Bahdanau) attention.

    Args:
        config: the architecture.
        source_size: source vocabulary size.
        target_size: target vocabulary size.
    """

    def __init__(self, config: ModelConfig, source_size: int, target_size: int) -> None:
        super().__init__()
        self.config = config
        e, h = config.embedding, config.hidden
        enc_out = h * (2 if config.bidirectional else 1)
        self.src_embed = nn.Embedding(source_size, e, padding_idx=0)
        self.tgt_embed = nn.Embedding(target_size, e, padding_idx=0)
        self.encoder = nn.GRU(e, h, batch_first=True, bidirectional=config.bidirectional)
        self.bridge = nn.Linear(enc_out, h)
        self.att_enc = nn.Linear(enc_out, h, bias=False)
        self.att_dec = nn.Linear(h, h)
        self.att_v = nn.Linear(h, 1, bias=False)
        self.decoder = nn.GRUCell(e + enc_out, h)
        self.out = nn.Linear(h + enc_out + e, target_size)
        self.drop = nn.Dropout(config.dropout)

    def encode(
        self, src: torch.Tensor, lengths: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Encode a padded batch.

        Args:
            src: (B, S) token ids, padded with 0.
            lengths: (B,) true lengths (at least 1).

        Returns:
            Encoder outputs (B, S, enc), their attention keys (B, S, H), the initial decoder
            state (B, H).
        """
        emb = self.drop(self.src_embed(src))
        packed = nn.utils.rnn.pack_padded_sequence(
            emb, lengths.cpu(), batch_first=True, enforce_sorted=False
        )
        out, last = self.encoder(packed)
        out, _ = nn.utils.rnn.pad_packed_sequence(out, batch_first=True, total_length=src.size(1))
        final = torch.cat([last[0], last[1]], dim=-1) if self.config.bidirectional else last[0]
        return out, self.att_enc(out), torch.tanh(self.bridge(final))

    def _step(
        self,
        prev: torch.Tensor,
        state: torch.Tensor,
        enc: torch.Tensor,
        keys: torch.Tensor,
        mask: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        emb = self.drop(self.tgt_embed(prev))
        scores = self.att_v(torch.tanh(keys + self.att_dec(state).unsqueeze(1))).squeeze(-1)
        scores = scores.masked_fill(~mask, float("-inf"))
        weights = torch.softmax(scores, dim=-1)
        context = torch.bmm(weights.unsqueeze(1), enc).squeeze(1)
        state = self.decoder(torch.cat([emb, context], dim=-1), state)
        logits = self.out(self.drop(torch.cat([state, context, emb], dim=-1)))
        return logits, state

    def forward(
        self,
        src: torch.Tensor,
        lengths: torch.Tensor,
        tgt: torch.Tensor,
        *,
        teacher_forcing: float = 1.0,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Training pass: logits for each target position.

        Args:
            src: (B, S) source ids.
            lengths: (B,) source lengths.
            tgt: (B, T) target ids starting with ``<s>`` (the logits predict ``tgt[:, 1:]``).
            teacher_forcing: probability, per step, of feeding the gold token rather than the
                model's own prediction.
            generator: random source for the teacher-forcing draws.

        Returns:
            (B, T-1, V) logits.
        """
        enc, keys, state = self.encode(src, lengths)
        mask = src != 0
        prev = tgt[:, 0]
        outs = []
        for t in range(1, tgt.size(1)):
            logits, state = self._step(prev, state, enc, keys, mask)
            outs.append(logits)
            if teacher_forcing >= 1.0:
                prev = tgt[:, t]
            else:
                draw = torch.rand((), generator=generator).item()
                prev = tgt[:, t] if draw < teacher_forcing else logits.argmax(-1).detach()
        return torch.stack(outs, dim=1)

    @torch.no_grad()
    def greedy(
        self,
        src: torch.Tensor,
        lengths: torch.Tensor,
        *,
        bos: int,
        eos: int,
        grammar: FormulaGrammar | SketchGrammar | None = None,
        referents: Sequence[Collection[str] | None] | None = None,
    ) -> list[list[int]]:
        """Greedy decoding, masked by the grammar when one is given.

        Args:
            src: (B, S) source ids.
            lengths: (B,) source lengths.
            bos: id of the start token.
            eos: id of the end token.
            grammar: the grammar over the target vocabulary, or None for free decoding.
            referents: per example, the atoms allowed (None: any atom of the vocabulary).

        Returns:
            Per example, the emitted ids without the end token.
        """
        batch = src.size(0)
        enc, keys, state = self.encode(src, lengths)
        mask = src != 0
        prev = torch.full((batch,), bos, dtype=torch.long)
        out: list[list[int]] = [[] for _ in range(batch)]
        done = [False] * batch
        states = [grammar.start() for _ in range(batch)] if grammar is not None else []
        limit = self.config.max_target_len
        for t in range(limit):
            logits, state = self._step(prev, state, enc, keys, mask)
            if grammar is not None:
                allowed = torch.zeros_like(logits, dtype=torch.bool)
                for b in range(batch):
                    refs = referents[b] if referents is not None else None
                    ids = grammar.allowed(states[b], limit - t, refs)  # type: ignore[arg-type]
                    allowed[b, ids or [eos]] = True
                logits = logits.masked_fill(~allowed, float("-inf"))
            choice = logits.argmax(-1)
            for b in range(batch):
                if done[b]:
                    continue
                tok = int(choice[b])
                if grammar is not None:
                    states[b] = grammar.step(states[b], tok)  # type: ignore[arg-type]
                if tok == eos:
                    done[b] = True
                else:
                    out[b].append(tok)
            if all(done):
                break
            prev = choice
        return out
