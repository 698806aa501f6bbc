"""Synthetic batches for smoke runs, tests and benchmarks (no dataset needed)."""

from __future__ import annotations

import torch

from conceptact.concepts import ConceptSchema
from conceptact.constants import ACTION, ACTION_IS_PAD, CONCEPTS, OBS_STATE, TASK, image_key

# The smallest ACT-family policy worth testing: a training step or a rollout step takes milliseconds.
TINY_POLICY = dict(
    pretrained_backbone=False,
    dim_model=32,
    n_heads=2,
    dim_feedforward=64,
    n_encoder_layers=2,
    n_vae_encoder_layers=1,
    chunk_size=5,
    n_action_steps=5,
    image_size=(64, 64),
    dropout=0.0,
)


SYNTHETIC_DESCRIPTIONS = (
    "Pick up the red cube at location 1 and place it in area A",
    "Pick up the blue cylinder at location 4 and place it in area B",
)


def synthetic_batch(
    config, batch_size: int = 2, schema: ConceptSchema | None = None, generator: torch.Generator | None = None
) -> dict[str, torch.Tensor]:
    """Random observation/action batch shaped for ``config``; concept targets when a schema is given."""
    g = generator or torch.Generator().manual_seed(0)
    H, W = config.image_size
    batch = {
        OBS_STATE: torch.randn(batch_size, config.state_dim, generator=g),
        ACTION: torch.randn(batch_size, config.chunk_size, config.action_dim, generator=g),
        ACTION_IS_PAD: torch.zeros(batch_size, config.chunk_size, dtype=torch.bool),
    }
    for cam in config.cameras:
        batch[image_key(cam)] = torch.rand(batch_size, 3, H, W, generator=g)
    batch[TASK] = [SYNTHETIC_DESCRIPTIONS[i % 2] for i in range(batch_size)]  # as a DataLoader collates them
    if schema is not None:
        batch[CONCEPTS] = torch.stack([torch.randint(0, n, (batch_size,), generator=g) for n in schema.sizes], dim=1)
    return batch
