"""Batches as a pure function of (seed, step): resuming at step s replays exactly the batches of an
uninterrupted run, and each process of a data-parallel run takes its own slice of the same global batch.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import Sampler


class StepBatchSampler(Sampler[list[int]]):
    """Epoch e shuffles with ``seed`` and e; step s takes global batch s of that stream (drop-last)."""

    def __init__(
        self, num_samples: int, batch_size: int, seed: int, start_step: int = 0, rank: int = 0, world_size: int = 1
    ):
        if num_samples < batch_size:
            raise ValueError(f"the training split has {num_samples} frames, fewer than batch_size={batch_size}")
        if batch_size % world_size:
            raise ValueError(f"batch_size={batch_size} must be divisible by the number of processes ({world_size})")
        self.n, self.batch_size, self.seed = num_samples, batch_size, seed
        self.start_step, self.rank, self.world_size = start_step, rank, world_size
        self.per_epoch = num_samples // batch_size
        self._cached_epoch, self._cached_perm = -1, torch.empty(0, dtype=torch.long)

    def _permutation(self, epoch: int) -> torch.Tensor:
        if epoch != self._cached_epoch:  # one shuffle per epoch, however batches are asked for
            g = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
            self._cached_epoch, self._cached_perm = epoch, torch.randperm(self.n, generator=g)
        return self._cached_perm

    def batch(self, step: int) -> list[int]:
        epoch, k = divmod(step, self.per_epoch)
        full = self._permutation(epoch)[k * self.batch_size : (k + 1) * self.batch_size]  # global batch (batch_size,)
        return full[self.rank :: self.world_size].tolist()

    def __iter__(self) -> Iterator[list[int]]:
        step = self.start_step
        while True:
            yield self.batch(step)
            step += 1

    def __len__(self) -> int:  # infinite stream; DataLoader only needs this for its progress hints
        return 2**31 - 1
