"""Batches as a pure function of (seed, step): resuming at step s replays exactly the batches of an
uninterrupted run, and each process of a data-parallel run takes its own slice of the same global batch.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import Sampler


class StepBatchSampler(Sampler[list[int]]):
    """Epoch e shuffles with ``seed`` and e; step s takes global batch s of that stream (drop-last)."""

    def __init__(self, num_samples: int, batch_size: int, seed: int, start_step: int = 0,
                 rank: int = 0, world_size: int = 1):
        if num_samples < batch_size:
            raise ValueError(f"the training split has {num_samples} frames, fewer than batch_size={batch_size}")
        if batch_size % world_size:
            raise ValueError(f"batch_size={batch_size} must be divisible by the number of processes ({world_size})")
        self.n, self.batch_size, self.seed = num_samples, batch_size, seed
        self.start_step, self.rank, self.world_size = start_step, rank, world_size
        self.per_epoch = num_samples // batch_size

    def _permutation(self, epoch: int) -> torch.Tensor:
        g = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
        return torch.randperm(self.n, generator=g)

    def batch(self, step: int) -> list[int]:
        epoch, k = divmod(step, self.per_epoch)
        perm = self._permutation(epoch)
        full = perm[k * self.batch_size:(k + 1) * self.batch_size]  # the global batch (batch_size,)
        return full[self.rank::self.world_size].tolist()

    def __iter__(self) -> Iterator[list[int]]:
        step = self.start_step
        cached_epoch, perm = -1, None
        while True:
            epoch, k = divmod(step, self.per_epoch)
            if epoch != cached_epoch:
                cached_epoch, perm = epoch, self._permutation(epoch)
            full = perm[k * self.batch_size:(k + 1) * self.batch_size]
            yield full[self.rank::self.world_size].tolist()
            step += 1

    def __len__(self) -> int:  # infinite stream; DataLoader only needs this for its progress hints
        return 2**31 - 1
