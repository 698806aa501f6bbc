"""Image backbones returning a feature map: ImageNet ResNets (ACT §2.2, SPEC §2) and a small CNN for CPUs.

``norm="frozen_bn"`` (ACT): batch norm frozen to the pretrained ImageNet statistics (running statistics and
affine terms become buffers), because ACT trains with batch 8, far too small for batch statistics;
torchvision's ``FrozenBatchNorm2d`` does exactly that. From random initialisation, though, frozen batch
norm is the identity and the 18-layer network trains unnormalised (measured here: no grasp after 1000
steps). ``norm="group_norm"`` replaces it with GroupNorm (C/16 groups), independent of batch size, the
choice LeRobot's diffusion policy makes for the same reason; it cannot load ImageNet batch-norm weights.

``vision_backbone="cnn"`` is a plain stride-2 GroupNorm CNN (5×5 then 3×3 kernels, ``backbone_channels``
wide): with five layers its 96×128 input gives the same 3×4 map as ResNet-18 at a third of the training
step time on 2 CPU cores (``docs/learning.md``). It exists for training from scratch, where ImageNet
features are not available anyway.
"""

from __future__ import annotations

import torchvision
from torch import Tensor, nn
from torchvision.ops.misc import FrozenBatchNorm2d

_WEIGHTS = {
    "resnet18": "ResNet18_Weights.IMAGENET1K_V1",
    "resnet34": "ResNet34_Weights.IMAGENET1K_V1",
}
_CHANNELS = {"resnet18": 512, "resnet34": 512}
_NORMS = {
    "frozen_bn": FrozenBatchNorm2d,
    "group_norm": lambda channels: nn.GroupNorm(channels // 16, channels),
}


class PretrainedWeightsUnavailable(RuntimeError):
    """Raised instead of silently training from random weights when ImageNet weights can't be had."""


class ResNetBackbone(nn.Module):
    """(B, 3, H, W) ImageNet-normalised images → (B, C, H/32, W/32) features; shared by all cameras."""

    def __init__(self, name: str = "resnet18", pretrained: bool = True, norm: str = "frozen_bn"):
        super().__init__()
        if name not in _WEIGHTS:
            raise ValueError(f"vision_backbone={name!r}: expected one of {sorted(_WEIGHTS) + ['cnn']}")
        if norm not in _NORMS:
            raise ValueError(f"backbone_norm={norm!r}: expected one of {sorted(_NORMS)}")
        if pretrained and norm != "frozen_bn":
            raise ValueError(
                f"backbone_norm={norm!r} cannot load ImageNet batch-norm weights; "
                "use backbone_norm=frozen_bn with pretrained_backbone=true"
            )
        weights = _WEIGHTS[name] if pretrained else None
        try:
            resnet = getattr(torchvision.models, name)(weights=weights, norm_layer=_NORMS[norm])
        except Exception as err:  # URLError, hash mismatch, no cache: all mean "no weights"
            raise PretrainedWeightsUnavailable(
                f"could not obtain ImageNet weights {weights} for {name} ({type(err).__name__}: {err}). "
                "This machine may be offline; set pretrained_backbone=false "
                "(CLI: --policy.pretrained_backbone=false) to train from random initialisation."
            ) from err
        # Everything up to layer4; drop the global pool and classifier.
        self.body = nn.Sequential(
            *(getattr(resnet, n) for n in ("conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4"))
        )
        self.out_channels = _CHANNELS[name]

    def forward(self, images: Tensor) -> Tensor:
        return self.body(images)


class ConvBackbone(nn.Module):
    """(B, 3, H, W) → (B, C_last, H/2ⁿ, W/2ⁿ): n stride-2 conv → GroupNorm → ReLU blocks."""

    def __init__(self, channels: tuple[int, ...] = (32, 64, 128, 256, 256)):
        super().__init__()
        if not channels or min(channels) < 8:
            raise ValueError(f"backbone_channels={channels!r}: expected one or more widths, each ≥ 8")
        layers, c_in = [], 3
        for i, c in enumerate(channels):
            k = 5 if i == 0 else 3
            layers += [
                nn.Conv2d(c_in, c, k, stride=2, padding=k // 2, bias=False),
                nn.GroupNorm(max(1, c // 16), c),
                nn.ReLU(inplace=True),
            ]
            c_in = c
        self.body = nn.Sequential(*layers)
        self.out_channels = channels[-1]

    def forward(self, images: Tensor) -> Tensor:
        return self.body(images)


def make_backbone(config) -> nn.Module:
    """The backbone an ACT-family config names (``vision_backbone``, ``pretrained_backbone``, ``backbone_norm``)."""
    if config.vision_backbone == "cnn":
        if config.pretrained_backbone:
            raise ValueError("vision_backbone='cnn' has no pretrained weights; set pretrained_backbone=false")
        return ConvBackbone(tuple(config.backbone_channels))
    return ResNetBackbone(config.vision_backbone, config.pretrained_backbone, config.backbone_norm)
