"""ACT configuration. Defaults are the paper's appendix table (the ``paper`` preset); see ``PRESETS``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from conceptact.choices import check_fields, check_literal_fields


@dataclass
class ACTConfig:
    """Action Chunking with Transformers (Zhao et al. 2023) as configured in the paper's Table "ACT"."""

    type: ClassVar[str] = "act"

    # --- input / output features (SO-100: 6 joints in degrees, gripper 0–100) ----------------------------
    state_dim: int = 6
    action_dim: int = 6
    cameras: tuple[str, ...] = ("scene", "wrist")  # keys observation.images.<camera>, in this order
    image_size: tuple[int, int] = (96, 128)  # (H, W) the model sees; other sizes are resized by the processor

    # --- action chunking ---------------------------------------------------------------------------------
    chunk_size: int = 100  # k, actions predicted per query
    n_action_steps: int = 100  # actions executed per query (paper table: 100)
    temporal_ensemble_coeff: float | None = None  # m in exp(−m·i); needs n_action_steps = 1 (ACT: 0.01)

    # --- vision --------------------------------------------------------------------------------------------
    vision_backbone: str = "resnet18"  # resnet18 | resnet34 | cnn (small GroupNorm CNN, random init only)
    pretrained_backbone: bool = True  # ImageNet-1K V1; fails loudly offline (set False to train from scratch)
    backbone_norm: str = "frozen_bn"  # frozen_bn (ACT) | group_norm (for random init; see common/backbone.py)
    backbone_channels: tuple[int, ...] = (32, 64, 128, 256, 256)  # vision_backbone=cnn: one stride-2 layer each
    image_shift: int = 0  # training only: random shifts of up to ± this many pixels (common/augment.py); 0 = off
    # Training only: the share of samples whose joint state is replaced by the dataset's mean (common/augment.py),
    # so that the images must say where the object is; 0 = off.
    state_dropout: float = 0.0

    # --- transformer (paper: dim 512, 16 heads, ff 3200, 4 encoder / 1 decoder layers) ------------------
    dim_model: int = 512
    n_heads: int = 16
    dim_feedforward: int = 3200
    feedforward_activation: str = "relu"
    n_encoder_layers: int = 4
    # One decoder layer: the original ACT code built 7 but, through a bug, only ever used the first one
    # (LeRobot made the same call); the paper's table says 1.
    n_decoder_layers: int = 1
    pre_norm: bool = False
    dropout: float = 0.1

    # --- CVAE ----------------------------------------------------------------------------------------------
    use_vae: bool = True
    latent_dim: int = 32
    n_vae_encoder_layers: int = 4
    kl_weight: float = 10.0  # β in L_ACT

    # --- optimisation (read by the trainer; stored here so a checkpoint records how it was trained) ---------
    lr: float = 3e-5
    lr_backbone: float = 1e-5
    weight_decay: float = 1e-4

    def __post_init__(self) -> None:
        check_literal_fields(self)  # every field typed as a closed set, in this class and its subclasses
        self.cameras = tuple(self.cameras)
        self.backbone_channels = tuple(int(c) for c in self.backbone_channels)
        self.image_size = tuple(int(v) for v in self.image_size)
        positive = (
            "state_dim",
            "action_dim",
            "chunk_size",
            "n_action_steps",
            "dim_model",
            "n_heads",
            "dim_feedforward",
            "n_encoder_layers",
            "n_decoder_layers",
            "latent_dim",
        )
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{type(self).__name__}.{name}={getattr(self, name)!r}: must be ≥ 1")
        if not self.cameras:
            raise ValueError(f"{type(self).__name__}.cameras: at least one camera is required (ACT is vision-based)")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ValueError(f"{type(self).__name__}.image_size={self.image_size!r}: expected (H, W), each ≥ 32")
        if self.dim_model % self.n_heads:
            raise ValueError(
                f"{type(self).__name__}.dim_model={self.dim_model} must be divisible by n_heads={self.n_heads}"
            )
        if self.n_action_steps > self.chunk_size:
            raise ValueError(
                f"{type(self).__name__}.n_action_steps={self.n_action_steps} exceeds chunk_size={self.chunk_size}"
            )
        if self.temporal_ensemble_coeff is not None and self.n_action_steps != 1:
            raise ValueError(
                f"{type(self).__name__}.temporal_ensemble_coeff={self.temporal_ensemble_coeff} "
                f"needs n_action_steps=1 (the policy is queried every step), got {self.n_action_steps}"
            )
        if self.use_vae and self.n_vae_encoder_layers < 1:
            raise ValueError(f"{type(self).__name__}.n_vae_encoder_layers must be ≥ 1 when use_vae is set")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"{type(self).__name__}.dropout={self.dropout}: expected 0 ≤ dropout < 1")
        if not 0.0 <= self.state_dropout < 1.0:
            raise ValueError(f"{type(self).__name__}.state_dropout={self.state_dropout}: expected 0 ≤ p < 1")
        if not 0 <= self.image_shift < min(self.image_size) // 4:
            raise ValueError(
                f"{type(self).__name__}.image_shift={self.image_shift}: expected 0 ≤ shift < "
                f"{min(self.image_size) // 4} (a quarter of the image's shorter side)"
            )

    # --- serialisation -------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out = {"type": self.type}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ACTConfig:
        data = dict(data)
        kind = data.pop("type", cls.type)
        if kind != cls.type:
            raise ValueError(f"config is for policy type {kind!r}, not {cls.type!r}")
        check_fields("policy config", data, cls, f"{cls.__name__} field")
        return cls(**data)

    def replace(self, **changes: Any) -> ACTConfig:
        return dataclasses.replace(self, **changes)


# Presets are overrides on top of the dataclass defaults (which are the `paper` preset); a preset field a
# method lacks (ConceptACT's `concept_proj_init` for ACT) is skipped for that method.
# `cpu`: learns the simulated sorting task on 2 CPU cores in minutes (every choice is measured in
# docs/learning.md; the trainer's side, cosine decay after 100 warm-up steps, is training/config.py's):
# - vision_backbone=cnn: ImageNet weights can't be downloaded offline, and from random init a 5-layer
#   GroupNorm CNN gives ResNet-18's 3×4 feature map at a third of its step time (139 vs 444 ms);
# - backbone_norm=group_norm only matters if vision_backbone is overridden to a ResNet (frozen batch norm of
#   a random network normalises nothing);
# - d=256 / ff 1024 / 2 VAE layers: the paper model's width is not what limits learning in minutes;
# - chunk 20 (0.67 s at 30 Hz), executed with temporal ensembling (m = 0.01, queried every step): executing
#   chunks open loop carried the approach's error into the close (same weights: 70 % → 100 % grasp);
# - dropout 0: nothing to regularise after a few passes over the data, and its sampling cost 9 % of a step;
# - lr 3e-4 for backbone and transformer alike (the backbone trains from scratch too);
# - concept_proj_init=identity (ConceptACT): its concept layer starts as the plain encoder layer;
# - concept_weight λ = 0.05 (concept methods; the paper's is 0.2): at a budget of a few thousand steps the
#   concept loss competes with the action loss (ConceptACT, 5000 steps: held-out grasp 80 % at 0.05 against
#   40 % at 0.2, validation L1 0.122 against 0.142). On the sorting demo's 120 demonstrations it steers the
#   held-out yellow rectangle as often as 0.1 over two seeds (10 against 12 of 20 to B) and grasps more
#   (held-out 95 / 85 % against 85 / 70 %; docs/learning.md P8, P13); on ordering 0.1 lost 1.7 points (O3).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "cpu": {
        "pretrained_backbone": False,
        "vision_backbone": "cnn",
        "backbone_norm": "group_norm",
        "dim_model": 256,
        "n_heads": 8,
        "dim_feedforward": 1024,
        "n_vae_encoder_layers": 2,
        "chunk_size": 20,
        "n_action_steps": 1,
        "temporal_ensemble_coeff": 0.01,
        "dropout": 0.0,
        "lr": 3e-4,
        "lr_backbone": 3e-4,
        "concept_proj_init": "identity",
        "concept_weight": 0.05,
    },
}
