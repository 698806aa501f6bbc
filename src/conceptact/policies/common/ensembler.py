"""Temporal ensembling of overlapping action chunks (ACT §2.2; SPEC §2 pitfalls).

The policy is queried every step. At step t, every chunk predicted at t−i (i < T) holds a prediction for t;
they are averaged with weights exp(−m·j), where j = 0 is the *oldest* prediction (as in the original ACT
code: with m > 0 older predictions weigh more, which smooths the trajectory).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor


class TemporalEnsembler:
    def __init__(self, coeff: float, chunk_size: int):
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be ≥ 1, got {chunk_size}")
        self.coeff = float(coeff)
        self.chunk_size = chunk_size
        self.reset()

    def reset(self) -> None:
        self._chunks: list[Tensor] = []  # newest last; each (B, T, A), aligned so index 0 = its query step
        self._step = 0

    def select_rows(self, index: Tensor) -> None:
        """Keep only these batch rows of every stored chunk (their episodes go on; the others ended)."""
        self._chunks = [c[index.to(c.device)] for c in self._chunks]  # each (B', T, A)

    def update(self, chunk: Tensor) -> Tensor:
        """Add the chunk predicted at the current step; return the ensembled action for this step, (B, A)."""
        if chunk.dim() != 3 or chunk.shape[1] != self.chunk_size:
            raise ValueError(f"expected a (B, {self.chunk_size}, A) chunk, got {tuple(chunk.shape)}")
        self._chunks.append(chunk)
        if len(self._chunks) > self.chunk_size:  # a chunk older than T steps has no prediction for now
            self._chunks.pop(0)
        n = len(self._chunks)
        # Chunk k (0 = oldest) was predicted n−1−k steps ago, so its entry for now is index n−1−k.
        preds = torch.stack([c[:, n - 1 - k] for k, c in enumerate(self._chunks)], dim=0)  # (n, B, A)
        weights = torch.tensor(
            [math.exp(-self.coeff * j) for j in range(n)], dtype=preds.dtype, device=preds.device
        )  # (n,), j = 0 oldest
        self._step += 1
        return (weights[:, None, None] * preds).sum(0) / weights.sum()
