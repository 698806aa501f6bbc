"""Fixed sinusoidal position embeddings (1-D for the VAE encoder, 2-D for image feature maps), as in ACT/DETR."""

from __future__ import annotations

import math

import torch
from torch import Tensor


def sinusoidal_1d(num_positions: int, dim: int) -> Tensor:
    """(num_positions, dim) table: sin on even channels, cos on odd ones (Vaswani et al. 2017)."""
    # Computed in float64 and rounded once, as the original ACT code (numpy) does: LeRobot stores that
    # table in its checkpoints, and float32 angles drift by ~1e-5 at position 100.
    position = torch.arange(num_positions, dtype=torch.float64)[:, None]  # (N, 1)
    div = 10000.0 ** (-torch.arange(0, dim, 2, dtype=torch.float64) / dim)  # (D/2,)
    table = torch.zeros(num_positions, dim, dtype=torch.float64)
    table[:, 0::2] = torch.sin(position * div)
    table[:, 1::2] = torch.cos(position * div[: dim // 2])
    return table.float()


def sinusoidal_2d(height: int, width: int, dim: int, temperature: float = 10000.0) -> Tensor:
    """(dim, height, width) DETR-style embedding: half the channels encode y, half x, normalised to 2π."""
    if dim % 2:
        raise ValueError(f"2-D sinusoidal embedding needs an even dim, got {dim}")
    half = dim // 2
    eps = 1e-6
    y = torch.arange(1, height + 1, dtype=torch.float32)[:, None].expand(height, width)
    x = torch.arange(1, width + 1, dtype=torch.float32)[None, :].expand(height, width)
    y = y / (height + eps) * 2 * math.pi
    x = x / (width + eps) * 2 * math.pi
    freq = temperature ** (2 * (torch.arange(half, dtype=torch.float32) // 2) / half)  # (D/2,)
    pos_x = x[..., None] / freq  # (H, W, D/2)
    pos_y = y[..., None] / freq
    pos_x = torch.stack((pos_x[..., 0::2].sin(), pos_x[..., 1::2].cos()), dim=3).flatten(2)
    pos_y = torch.stack((pos_y[..., 0::2].sin(), pos_y[..., 1::2].cos()), dim=3).flatten(2)
    return torch.cat((pos_y, pos_x), dim=2).permute(2, 0, 1)  # (D, H, W)
