"""ACT weights under LeRobot's names (``lerobot.policies.act``'s ``ACTPolicy.state_dict()``), both ways.

The two networks are the same maths with different module names (LeRobot keeps the original ACT code's);
this table is the whole difference, so a checkpoint moves between the projects without LeRobot installed,
and the speed comparison (``benchmarks/bench_vs_lerobot.py``) runs both on identical weights.
LeRobot also stores its fixed VAE position table (``vae_encoder_pos_enc``), which ours rebuilds.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from conceptact.policies.common.position import sinusoidal_1d

# (ours, LeRobot's) name prefixes of the top-level modules.
_MODULES = (
    ("vae_cls.", "model.vae_encoder_cls_embed."),
    ("vae_state_proj.", "model.vae_encoder_robot_state_input_proj."),
    ("vae_action_proj.", "model.vae_encoder_action_input_proj."),
    ("vae_encoder.", "model.vae_encoder."),
    ("vae_latent_proj.", "model.vae_encoder_latent_output_proj."),
    ("backbone.body.0.", "model.backbone.conv1."),
    ("backbone.body.1.", "model.backbone.bn1."),
    *((f"backbone.body.{i + 4}.", f"model.backbone.layer{i + 1}.") for i in range(4)),
    ("image_proj.", "model.encoder_img_feat_input_proj."),
    ("latent_proj.", "model.encoder_latent_input_proj."),
    ("state_proj.", "model.encoder_robot_state_input_proj."),
    ("token_pos.", "model.encoder_1d_feature_pos_embed."),
    ("encoder.", "model.encoder."),
    ("decoder.", "model.decoder."),
    ("query_pos.", "model.decoder_pos_embed."),
    ("action_head.", "model.action_head."),
)
# (ours, LeRobot's) names inside a transformer layer.
_IN_LAYER = ((".ff.net.0.", ".linear1."), (".ff.net.3.", ".linear2."), (".cross_attn.", ".multihead_attn."))
VAE_POSITIONS = "model.vae_encoder_pos_enc"


def _rename(name: str, pairs, reverse: bool) -> str | None:
    for ours, theirs in pairs:
        src, dst = (theirs, ours) if reverse else (ours, theirs)
        if name.startswith(src):
            name = dst + name[len(src) :]
            break
    else:
        return None
    for ours, theirs in _IN_LAYER:
        src, dst = (theirs, ours) if reverse else (ours, theirs)
        name = name.replace(src, dst)
    return name


def to_lerobot(state_dict: Mapping[str, Tensor], config) -> dict[str, Tensor]:
    """Our ``ACT.state_dict()`` → LeRobot's ``ACTPolicy.state_dict()`` (plain ACT with a ResNet backbone)."""
    if config.vision_backbone not in ("resnet18", "resnet34"):
        raise ValueError(f"LeRobot's ACT has a torchvision ResNet backbone; this config has {config.vision_backbone!r}")
    out = {}
    for name, value in state_dict.items():
        new = _rename(name, _MODULES, reverse=False)
        if new is None:
            raise KeyError(f"{name!r} has no counterpart in LeRobot's ACT (is this a plain ACT checkpoint?)")
        out[new] = value
    if config.use_vae:
        out[VAE_POSITIONS] = sinusoidal_1d(2 + config.chunk_size, config.dim_model)[None]
    return out


def from_lerobot(state_dict: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """LeRobot's ``ACTPolicy.state_dict()`` → our ``ACT.state_dict()``; its VAE position table is checked
    against ours (a mismatch means a model we do not reproduce), then dropped.
    """
    out = {}
    for name, value in state_dict.items():
        if name == VAE_POSITIONS:
            ours = sinusoidal_1d(value.shape[1], value.shape[2])[None]
            if not torch.allclose(value.float(), ours, atol=1e-5):
                raise ValueError(f"{VAE_POSITIONS}: not the standard sinusoidal table this ACT uses")
            continue
        new = _rename(name, _MODULES, reverse=True)
        if new is None:
            raise KeyError(f"{name!r}: not part of LeRobot's ACT as this project reproduces it")
        out[new] = value
    return out
