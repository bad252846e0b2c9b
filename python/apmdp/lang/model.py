"""The sequence-to-sequence network: GRU encoder, GRU decoder with additive attention.

One architecture serves both the paper's baseline (embeddings 50, hidden 256, one
unidirectional layer, reversed source) and the lifted model (a small bidirectional encoder
over lifted commands). Decoding is greedy, masked by a grammar, in
:func:`apmdp.lang.backend.greedy_decode` (shared with the ONNX export of the network).
:class:`ModelConfig` lives in :mod:`apmdp.lang.config` (no torch) and is re-exported here.

This module imports torch; import it only through :func:`apmdp.lang._torch.require_torch`.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import torch
from torch import nn

from apmdp.lang.config import ModelConfig
from apmdp.lang.grammar import FormulaGrammar
from apmdp.lang.sketch import SketchGrammar

__all__ = ["ModelConfig", "Seq2Seq"]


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

        The loop is :func:`apmdp.lang.backend.greedy_decode`, the one every backend uses.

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
        from apmdp.lang.backend import greedy_decode
        from apmdp.lang.torch_backend import TorchBackend

        return greedy_decode(
            TorchBackend(self),
            src.cpu().numpy().astype("int64", copy=False),
            lengths.cpu().numpy().astype("int64", copy=False),
            bos=bos,
            eos=eos,
            max_len=self.config.max_target_len,
            grammar=grammar,
            referents=referents,
        )
