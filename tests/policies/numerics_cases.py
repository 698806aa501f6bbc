"""The fixed cases of the numerics reference: small models of every method, in post- and pre-norm, on a
batch with padded action steps, run through training (loss, gradients) and inference (action chunk).

Weights are drawn per parameter name (not in construction order), so a refactor that builds the same
parameters differently still meets the same numbers; gradients are summarised by their norm and their
projection on a fixed random direction, which any change to a gradient moves.
"""

import zlib

import torch

from conceptact.constants import ACTION_IS_PAD
from conceptact.policies import CONCEPT_METHODS, make_config, make_policy
from conceptact.testing import TINY_POLICY, synthetic_batch
from tests.policies.conftest import SCHEMA

_BASE = {
    **TINY_POLICY,
    "vision_backbone": "cnn",
    "backbone_norm": "group_norm",
    "backbone_channels": (8, 8, 16),
    "image_size": (32, 32),
    "dim_model": 16,
    "dim_feedforward": 24,
    "n_vae_encoder_layers": 2,
    "n_decoder_layers": 2,
    "chunk_size": 8,
    "n_action_steps": 8,
}
CASES = {"post_norm": {}, "pre_norm": {"pre_norm": True}}


def _generator(name: str) -> torch.Generator:
    return torch.Generator().manual_seed(zlib.crc32(name.encode()))


def case_policy(method: str, case: str, **overrides):
    extra = {"concept_schema": SCHEMA} if method in CONCEPT_METHODS else {}
    policy = make_policy(make_config(method, "paper", **{**_BASE, **CASES[case], **extra, **overrides}))
    with torch.no_grad():
        for name, p in policy.model.named_parameters():
            noise = torch.randn(p.shape, generator=_generator(name))
            if p.dim() > 1:
                p.copy_(noise / p[0].numel() ** 0.5)
            elif "norm" in name and name.endswith("weight"):
                p.copy_(1 + 0.1 * noise)
            else:
                p.copy_(0.1 * noise)
    return policy


def case_batch(config) -> dict[str, torch.Tensor]:
    batch = synthetic_batch(config, 3, SCHEMA, generator=torch.Generator().manual_seed(1))
    pad = torch.zeros_like(batch[ACTION_IS_PAD])
    pad[0, -3:] = True  # an episode's last frames: the tail of the chunk is padding
    batch[ACTION_IS_PAD] = pad
    return batch


def run_case(policy, batch) -> dict[str, torch.Tensor]:
    """Loss terms and gradients of one training forward (fixed VAE noise), then the eval-mode chunk."""
    policy.train()
    torch.manual_seed(2)
    loss, metrics = policy(batch)
    policy.zero_grad(set_to_none=True)
    loss.backward()
    out = {f"metric/{k}": torch.tensor(v, dtype=torch.float64) for k, v in metrics.items()}
    for name, p in policy.model.named_parameters():
        if p.grad is not None:
            g = p.grad.detach().double()
            direction = torch.randn(g.shape, generator=_generator(name), dtype=torch.float64)
            out[f"grad/{name}"] = torch.stack([g.norm(), (g * direction).sum()])
    policy.eval()
    obs = {k: v for k, v in batch.items() if k.startswith("observation.") or k == "task"}
    out["chunk"] = policy.predict_chunk(obs)
    return out
