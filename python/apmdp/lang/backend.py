"""Greedy decoding shared by every backend: numpy arrays in, token ids out.

A backend runs the network; the loop here decides. A backend provides two functions on
numpy arrays:

- ``encode(src, lengths) -> (enc, keys, state)``: the encoder outputs ``(B, S, E)``, their
  attention keys ``(B, S, H)`` and the initial decoder state ``(B, H)`` of a padded batch
  of source ids ``(B, S)`` (int64, padded with 0) with their lengths ``(B,)`` (int64);
- ``step(prev, state, enc, keys, mask) -> (logits, state)``: one decoder step with its
  attention, from the previous token ids ``(B,)``, the state ``(B, H)`` and the source
  mask ``(B, S)`` (bool, ``src != 0``): the logits ``(B, V)`` and the next state.

Two backends implement it: :class:`apmdp.lang.torch_backend.TorchBackend` (the PyTorch
network, for ``.pt`` checkpoints and training) and
:class:`apmdp.lang.onnx_backend.OnnxBackend` (two ONNX Runtime sessions, for the exported
model that ships). :func:`greedy_decode` masks each step's logits by the grammar (and the
coverage of the command's places) and takes the argmax, exactly as for both, so the same
network gives the same tokens on either (the torch path is bit for bit the decoding that
``Seq2Seq.greedy`` did before the split).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from apmdp.lang.grammar import FormulaGrammar
    from apmdp.lang.sketch import SketchGrammar

__all__ = ["Backend", "greedy_decode"]


class Backend(Protocol):
    """What :func:`greedy_decode` needs from a network (see the module docstring)."""

    #: ``"torch"`` or ``"onnx"``.
    name: str

    def encode(
        self, src: np.ndarray, lengths: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Encode a padded batch: ``(enc, keys, state)``."""
        ...

    def step(
        self,
        prev: np.ndarray,
        state: np.ndarray,
        enc: np.ndarray,
        keys: np.ndarray,
        mask: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One decoder step: ``(logits, next_state)``."""
        ...

    def parameter_count(self) -> int:
        """Number of trained parameters."""
        ...


def greedy_decode(
    backend: Backend,
    src: np.ndarray,
    lengths: np.ndarray,
    *,
    bos: int,
    eos: int,
    max_len: int,
    grammar: FormulaGrammar | SketchGrammar | None = None,
    referents: Sequence[Collection[str] | None] | None = None,
) -> list[list[int]]:
    """Greedy decoding, masked by the grammar when one is given.

    At each step the logits of the tokens the grammar does not allow (within the remaining
    length, with every referent still to be used) are set to ``-inf`` and the argmax is
    taken (the first maximum on ties, as ``torch.argmax``). An example whose grammar allows
    nothing may only end.

    Args:
        backend: the network.
        src: (B, S) source ids, int64, padded with 0.
        lengths: (B,) source lengths, int64 (each at least 1).
        bos: id of the start token.
        eos: id of the end token.
        max_len: the most tokens decoded per example (the end token included).
        grammar: the grammar over the target vocabulary, or None for free decoding.
        referents: per example, the atoms allowed (None: any atom of the vocabulary).

    Returns:
        Per example, the emitted ids without the end token.
    """
    batch = int(src.shape[0])
    enc, keys, state = backend.encode(src, lengths)
    mask = src != 0
    prev = np.full((batch,), bos, dtype=np.int64)
    out: list[list[int]] = [[] for _ in range(batch)]
    done = [False] * batch
    states = [grammar.start() for _ in range(batch)] if grammar is not None else []
    for t in range(max_len):
        logits, state = backend.step(prev, state, enc, keys, mask)
        if grammar is not None:
            allowed = np.zeros(logits.shape, dtype=bool)
            for b in range(batch):
                if done[b]:  # its choice is ignored; the end token keeps the row finite
                    allowed[b, eos] = True
                    continue
                refs = referents[b] if referents is not None else None
                ids = grammar.allowed(states[b], max_len - t, refs)  # type: ignore[arg-type]
                allowed[b, ids or [eos]] = True
            logits = np.where(allowed, logits, -np.inf)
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
        prev = choice.astype(np.int64, copy=False)
    return out
