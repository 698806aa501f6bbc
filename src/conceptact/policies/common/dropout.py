"""Dropout whose CPU mask costs a fifth of torch's.

torch's CPU dropout draws one Bernoulli sample per element from a scalar generator, ≈ 10 ns each on this
machine: at the paper's ACT shape (25 M dropped-or-kept values per step) that was 15 % of a training step.
The same decision can be read off 16 random bits per element, so one 32-bit draw (``random_``, ≈ 2 ns)
serves two elements. ``random_`` fills an int32 with 31 random bits: viewed as two int16 halves, the low
half is uniform over all 16 bits and the high half over 15, so each half gets its own threshold. The drop
probability is thereby rounded to a multiple of 1/32768 (0.1 becomes 0.100006) and the kept values are
scaled by the exact 1/(1 − p) of that rounded p, so the expectation is preserved exactly. Draws come from
torch's global generator: seeding and the RNG state saved with checkpoints cover them as before.
Off the CPU, torch's own (fused) dropout is used.
"""

from __future__ import annotations

import math
import sys

import torch
import torch.nn.functional as F
from torch import Tensor, nn

_LEVELS = 1 << 15  # resolution of the drop probability: the high half's 15 random bits


def dropout(x: Tensor, p: float, training: bool = True) -> Tensor:
    """``F.dropout(x, p, training)`` in distribution (p rounded to a multiple of 2⁻¹⁵ on the CPU)."""
    if not training or p == 0.0:
        return x
    if x.device.type != "cpu" or p >= 1.0:
        return F.dropout(x, p, training=True)
    return x * keep_mask(x.shape, p).to(x.dtype).mul_(_LEVELS / (_LEVELS - _threshold(p)))


def keep_mask(shape: torch.Size | tuple[int, ...], p: float) -> Tensor:
    """Boolean mask, each entry kept with probability 1 − p (p rounded as above), independently."""
    n = math.prod(shape)
    bits = torch.empty((n + 1) // 2, dtype=torch.int32).random_().view(torch.int16).view(-1, 2)
    t = _threshold(p)
    low, high = t * 2 - (1 << 15), t  # drop below: low half uniform on [-2¹⁵, 2¹⁵), high half on [0, 2¹⁵)
    if sys.byteorder != "little":
        low, high = high, low
    keep = torch.empty(bits.shape, dtype=torch.bool)
    torch.ge(bits[:, 0], low, out=keep[:, 0])  # two strided compares: 3× faster than one broadcast one
    torch.ge(bits[:, 1], high, out=keep[:, 1])
    return keep.view(-1)[:n].view(shape)


def _threshold(p: float) -> int:
    return min(_LEVELS - 1, round(p * _LEVELS))


class Dropout(nn.Dropout):
    """``nn.Dropout`` (same ``p``, same place in ``state_dict``-free module trees) with the fast CPU mask."""

    def forward(self, x: Tensor) -> Tensor:
        return dropout(x, self.p, self.training)
