"""Training-time image augmentation: random shifts (DrQ, Kostrikov et al. 2020), off by default."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def random_shift(images: Tensor, pad: int) -> Tensor:
    """Shift each image of (B, C, H, W) by its own random offset in [−pad, pad]² pixels, edges replicated.

    With a few dozen demonstrations a policy can key its actions to exact pixel positions; small shifts
    make it read where things are relative to each other. The wrist camera's close view is shifted too.
    """
    if pad <= 0:
        return images
    B, _, H, W = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    dy, dx = torch.randint(0, 2 * pad + 1, (2, B)).tolist()
    return torch.stack([padded[i, :, y : y + H, x : x + W] for i, (y, x) in enumerate(zip(dy, dx))])
