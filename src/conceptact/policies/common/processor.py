"""Turns raw observations and dataset batches into the normalised tensors an ACT-family model sees.

Kept outside the ``nn.Module`` (STYLE §6, as LeRobot's processors): the model is pure maths on normalised
tensors, while this object validates keys and shapes, normalises state and action with dataset mean/std,
normalises images with ImageNet statistics (what the ResNet backbone expects), and un-normalises actions.
The statistics travel with the checkpoint (``stats.safetensors``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from conceptact.constants import ACTION, ACTION_IS_PAD, CONCEPTS, OBS_STATE, image_key

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
_EPS = 1e-8


def _as_tensor(value, key: str) -> Tensor:
    if isinstance(value, Tensor):
        return value
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    try:
        return torch.as_tensor(value)
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{key!r}: expected an array or tensor, got {type(value).__name__}") from err


class ACTProcessor:
    """Validation + normalisation for one policy config; ``stats`` maps feature → {"mean", "std", ...}."""

    def __init__(self, config, stats: Mapping[str, Mapping[str, object]] | None = None):
        self.config = config
        self.stats: dict[str, dict[str, Tensor]] = {}
        for key, dim in ((OBS_STATE, config.state_dim), (ACTION, config.action_dim)):
            entry = (stats or {}).get(key)
            mean = torch.zeros(dim) if entry is None else _as_tensor(entry["mean"], key).float().reshape(-1)
            std = torch.ones(dim) if entry is None else _as_tensor(entry["std"], key).float().reshape(-1)
            if mean.numel() != dim or std.numel() != dim:
                raise ValueError(
                    f"statistics for {key!r} have size {mean.numel()}, expected {dim} "
                    f"(the policy's {'state' if key == OBS_STATE else 'action'}_dim)"
                )
            self.stats[key] = {"mean": mean, "std": std.clamp_min(_EPS)}
        self._img_mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
        self._img_std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)

    # --- statistics I/O (flat dict for safetensors) -------------------------------------------------
    def state_dict(self) -> dict[str, Tensor]:
        return {f"{k}.{s}": v.contiguous() for k, d in self.stats.items() for s, v in d.items()}

    @classmethod
    def from_state_dict(cls, config, flat: Mapping[str, Tensor]) -> ACTProcessor:
        stats: dict[str, dict[str, Tensor]] = {}
        for name, value in flat.items():
            key, stat = name.rsplit(".", 1)
            stats.setdefault(key, {})[stat] = value
        return cls(config, stats)

    # --- observations --------------------------------------------------------------------------------
    def observation(self, obs: Mapping[str, object], device: torch.device) -> tuple[Tensor, list[Tensor]]:
        """Raw observation (single or batched) → normalised state (B, S) and one (B, 3, H, W) per camera."""
        if OBS_STATE not in obs:
            raise KeyError(f"observation lacks {OBS_STATE!r}; keys present: {sorted(obs)}")
        state = _as_tensor(obs[OBS_STATE], OBS_STATE).to(device=device, dtype=torch.float32)
        if state.dim() == 1:
            state = state[None]
        if state.dim() != 2 or state.shape[-1] != self.config.state_dim:
            raise ValueError(
                f"{OBS_STATE!r} has shape {tuple(state.shape)}; expected (B, {self.config.state_dim}) "
                f"or ({self.config.state_dim},)"
            )
        state = (state - self._s(OBS_STATE, "mean", device)) / self._s(OBS_STATE, "std", device)
        images = [self._image(obs, image_key(cam), state.shape[0], device) for cam in self.config.cameras]
        return state, images

    def _image(self, obs: Mapping[str, object], key: str, batch: int, device: torch.device) -> Tensor:
        if key not in obs:
            raise KeyError(
                f"observation lacks camera {key!r} (policy cameras: {list(self.config.cameras)}); "
                f"keys present: {sorted(obs)}"
            )
        img = _as_tensor(obs[key], key).to(device)
        if img.dim() == 3:
            img = img[None]
        if img.dim() != 4:
            raise ValueError(f"{key!r} has shape {tuple(img.shape)}; expected (3, H, W), (H, W, 3) or batched")
        if img.shape[1] != 3 and img.shape[-1] == 3:  # (B, H, W, 3), e.g. a rendered uint8 frame
            img = img.permute(0, 3, 1, 2)
        if img.shape[1] != 3:
            raise ValueError(f"{key!r} has shape {tuple(img.shape)}; expected 3 colour channels")
        if img.shape[0] != batch:
            raise ValueError(f"{key!r} has batch size {img.shape[0]} but {OBS_STATE!r} has {batch}")
        img = img.float() / 255.0 if img.dtype == torch.uint8 else img.float()
        size = tuple(self.config.image_size)
        if tuple(img.shape[-2:]) != size:
            img = F.interpolate(img, size=size, mode="bilinear", antialias=True, align_corners=False)
        return (img - self._img_mean.to(device)) / self._img_std.to(device)

    # --- actions and targets -------------------------------------------------------------------------
    def targets(self, batch: Mapping[str, object], device: torch.device) -> tuple[Tensor, Tensor]:
        """Training targets: normalised action chunk (B, T, A) and its padding mask (B, T)."""
        if ACTION not in batch:
            raise KeyError(f"training batch lacks {ACTION!r}; keys present: {sorted(batch)}")
        actions = _as_tensor(batch[ACTION], ACTION).to(device=device, dtype=torch.float32)
        expected = (self.config.chunk_size, self.config.action_dim)
        if actions.dim() != 3 or tuple(actions.shape[1:]) != expected:
            raise ValueError(f"{ACTION!r} has shape {tuple(actions.shape)}; expected (B, {expected[0]}, {expected[1]})")
        if ACTION_IS_PAD in batch:
            pad = _as_tensor(batch[ACTION_IS_PAD], ACTION_IS_PAD).to(device=device, dtype=torch.bool)
        else:
            pad = torch.zeros(actions.shape[:2], dtype=torch.bool, device=device)
        if pad.shape != actions.shape[:2]:
            raise ValueError(f"{ACTION_IS_PAD!r} has shape {tuple(pad.shape)}; expected {tuple(actions.shape[:2])}")
        return (actions - self._s(ACTION, "mean", device)) / self._s(ACTION, "std", device), pad

    def concepts(self, batch: Mapping[str, object], schema, device: torch.device) -> Tensor:
        """(B, K) int64 concept targets, −1 unknown; out-of-range indices are an error naming the class."""
        if CONCEPTS not in batch:
            raise KeyError(
                f"concept policies train on {CONCEPTS!r} targets; the batch has only {sorted(batch)} "
                "(does the dataset have meta/concepts.json?)"
            )
        c = _as_tensor(batch[CONCEPTS], CONCEPTS).to(device=device, dtype=torch.long)
        if c.dim() == 1:
            c = c[None]
        if c.dim() != 2 or c.shape[1] != len(schema):
            raise ValueError(
                f"{CONCEPTS!r} has shape {tuple(c.shape)}; expected (B, {len(schema)}) for classes {schema.names}"
            )
        for j, cls in enumerate(schema.classes):
            bad = (c[:, j] < -1) | (c[:, j] >= len(cls.values))
            if bool(bad.any()):
                value = int(c[:, j][bad][0])
                raise ValueError(f"concept {cls.name!r}: index {value} out of range -1..{len(cls.values) - 1}")
        return c

    def unnormalize_action(self, actions: Tensor) -> Tensor:
        device = actions.device
        return actions * self._s(ACTION, "std", device) + self._s(ACTION, "mean", device)

    def _s(self, key: str, stat: str, device: torch.device) -> Tensor:
        return self.stats[key][stat].to(device)
