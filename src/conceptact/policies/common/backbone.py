"""ResNet image backbone with frozen batch norm, returning the last feature map (ACT §2.2, SPEC §2).

Batch norm is frozen (running statistics and affine terms become buffers) because ACT trains with batch 8,
far too small for batch statistics; torchvision's ``FrozenBatchNorm2d`` does exactly that.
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


class PretrainedWeightsUnavailable(RuntimeError):
    """Raised instead of silently training from random weights when ImageNet weights can't be had."""


class ResNetBackbone(nn.Module):
    """(B, 3, H, W) ImageNet-normalised images → (B, C, H/32, W/32) features; shared by all cameras."""

    def __init__(self, name: str = "resnet18", pretrained: bool = True):
        super().__init__()
        if name not in _WEIGHTS:
            raise ValueError(f"vision_backbone={name!r}: expected one of {sorted(_WEIGHTS)}")
        weights = _WEIGHTS[name] if pretrained else None
        try:
            resnet = getattr(torchvision.models, name)(weights=weights, norm_layer=FrozenBatchNorm2d)
        except Exception as err:  # URLError, hash mismatch, no cache: all mean "no weights"
            raise PretrainedWeightsUnavailable(
                f"could not obtain ImageNet weights {weights} for {name} ({type(err).__name__}: {err}). "
                "This machine may be offline; set pretrained_backbone=false "
                "(CLI: --policy.pretrained_backbone=false) to train from random initialisation."
            ) from err
        # Everything up to layer4; drop the global pool and classifier.
        self.body = nn.Sequential(*(getattr(resnet, n) for n in
                                    ("conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4")))
        self.out_channels = _CHANNELS[name]

    def forward(self, images: Tensor) -> Tensor:
        return self.body(images)
