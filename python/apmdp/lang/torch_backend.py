"""The PyTorch backend: a :class:`~apmdp.lang.model.Seq2Seq` behind the numpy interface.

Used for ``.pt`` checkpoints and for the models that training builds; decoding itself is
:func:`apmdp.lang.backend.greedy_decode`, shared with the ONNX backend. This module imports
torch; import it only after :func:`apmdp.lang._torch.require_torch`.
"""

from __future__ import annotations

import numpy as np
import torch

from apmdp.lang.config import ModelConfig
from apmdp.lang.model import Seq2Seq

__all__ = ["TorchBackend"]


class TorchBackend:
    """A :class:`Seq2Seq` network as a decoding backend (see :mod:`apmdp.lang.backend`).

    Args:
        network: the network; a new one from ``config`` and the vocabulary sizes when None.
        config: the architecture (needed when ``network`` is None).
        source_size: source vocabulary size (needed when ``network`` is None).
        target_size: target vocabulary size (needed when ``network`` is None).
    """

    name = "torch"

    def __init__(
        self,
        network: Seq2Seq | None = None,
        *,
        config: ModelConfig | None = None,
        source_size: int = 0,
        target_size: int = 0,
    ) -> None:
        if network is None:
            if config is None:
                raise ValueError("TorchBackend needs a network or a config")
            network = Seq2Seq(config, source_size, target_size)
        self.network = network

    def encode(
        self, src: np.ndarray, lengths: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Encode a padded batch (the network is put in evaluation mode).

        Args:
            src: (B, S) int64 source ids, padded with 0.
            lengths: (B,) int64 lengths.

        Returns:
            ``(enc, keys, state)`` as float32 arrays.
        """
        if self.network.training:
            self.network.eval()
        with torch.inference_mode():
            enc, keys, state = self.network.encode(torch.from_numpy(src), torch.from_numpy(lengths))
        return enc.numpy(), keys.numpy(), state.numpy()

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
            ``(logits, next_state)``: (B, V) and (B, H) float32 arrays.
        """
        with torch.inference_mode():
            logits, nxt = self.network._step(
                torch.from_numpy(prev),
                torch.from_numpy(state),
                torch.from_numpy(enc),
                torch.from_numpy(keys),
                torch.from_numpy(mask),
            )
        return logits.numpy(), nxt.numpy()

    def parameter_count(self) -> int:
        """Number of trainable parameters."""
        return sum(p.numel() for p in self.network.parameters())
