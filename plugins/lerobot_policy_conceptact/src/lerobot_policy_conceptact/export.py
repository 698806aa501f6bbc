"""``python -m lerobot_policy_conceptact.export CHECKPOINT OUT``: a ``conceptact train`` checkpoint in
LeRobot's format (config, weights, pre/post-processors with the run's statistics), written by LeRobot's own
savers, so ``from_pretrained``, ``lerobot-eval``, ``lerobot-record --policy.path=OUT`` and ``push_to_hub`` take it.

ConceptACT, ConceptACT-Heads and LAV-ACT become the plugin's types, every field of the run's resolved policy
config in ``overrides`` (the exported policy is the trained one exactly, whatever preset it started from);
plain ACT with a ResNet backbone becomes LeRobot's own ``act``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature

from conceptact.constants import ACTION, OBS_STATE, image_key
from conceptact.policies import load_policy
from conceptact.policies.lerobot_checkpoint import LEROBOT_TYPES
from conceptact.training.checkpoint import resolve_policy_dir
from lerobot_policy_conceptact.processor_conceptact import make_pre_post_processors

_FEATURE_FIELDS = ("state_dim", "action_dim", "cameras", "image_size", "concept_schema")
LEROBOT_TYPE_OF = {method: kind for kind, method in LEROBOT_TYPES.items()}


def export(checkpoint: str | Path, out: str | Path) -> Path:
    source = resolve_policy_dir(Path(checkpoint))
    ours = load_policy(source)
    cfg = ours.config
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out}: not empty; choose a new directory for the exported policy")
    height, width = cfg.image_size
    inputs = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(cfg.state_dim,))}
    for cam in cfg.cameras:
        inputs[image_key(cam)] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, height, width))
    outputs = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(cfg.action_dim,))}
    stats = {key: dict(ours.processor.stats[key]) for key in (OBS_STATE, ACTION)}
    if ours.name == "act":
        policy, pre, post = _as_lerobot_act(ours, inputs, outputs, stats)
    else:
        policy, pre, post = _as_plugin_policy(ours, inputs, outputs, stats)
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


def _as_plugin_policy(ours, inputs, outputs, stats):
    from lerobot.policies.factory import get_policy_class

    cfg = ours.config
    kind = LEROBOT_TYPE_OF[ours.name]
    schema = getattr(cfg, "concept_schema", None)
    config = PreTrainedConfig.get_choice_class(kind)(
        input_features=inputs,
        output_features=outputs,
        device="cpu",
        push_to_hub=False,
        overrides={k: v for k, v in cfg.to_dict().items() if k not in ("type", *_FEATURE_FIELDS)},
        concept_schema={c.name: list(c.values) for c in schema.classes} if schema is not None else {},
    )
    policy = get_policy_class(kind)(config)
    policy.inner.model.load_state_dict(ours.model.state_dict())
    return (policy, *make_pre_post_processors(config, dataset_stats=stats))


def _as_lerobot_act(ours, inputs, outputs, stats):
    """Plain ACT becomes LeRobot's own ``act`` (same maths, LeRobot's module names: ``lerobot_format``).
    Its normaliser takes over the ImageNet image normalisation our processor applies inside.
    """
    from lerobot.policies.act.configuration_act import ACTConfig as LeRobotACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy as LeRobotACTPolicy
    from lerobot.policies.act.processor_act import make_act_pre_post_processors

    from conceptact.policies.act.lerobot_format import to_lerobot
    from conceptact.policies.common.processor import IMAGENET_MEAN, IMAGENET_STD

    cfg = ours.config
    if cfg.backbone_norm != "frozen_bn":
        raise ValueError(
            f"LeRobot's ACT has a frozen-batch-norm ResNet; this run's backbone_norm is {cfg.backbone_norm!r}"
        )
    config = LeRobotACTConfig(
        input_features=inputs,
        output_features=outputs,
        device="cpu",
        push_to_hub=False,
        chunk_size=cfg.chunk_size,
        n_action_steps=cfg.n_action_steps,
        temporal_ensemble_coeff=cfg.temporal_ensemble_coeff,
        vision_backbone=cfg.vision_backbone,
        pretrained_backbone_weights=None,
        pre_norm=cfg.pre_norm,
        dim_model=cfg.dim_model,
        n_heads=cfg.n_heads,
        dim_feedforward=cfg.dim_feedforward,
        feedforward_activation=cfg.feedforward_activation,
        n_encoder_layers=cfg.n_encoder_layers,
        n_decoder_layers=cfg.n_decoder_layers,
        use_vae=cfg.use_vae,
        latent_dim=cfg.latent_dim,
        n_vae_encoder_layers=cfg.n_vae_encoder_layers,
        dropout=cfg.dropout,
        kl_weight=cfg.kl_weight,
        optimizer_lr=cfg.lr,
        optimizer_lr_backbone=cfg.lr_backbone,
        optimizer_weight_decay=cfg.weight_decay,
    )
    policy = LeRobotACTPolicy(config)
    policy.load_state_dict(to_lerobot(ours.model.state_dict(), cfg), strict=True)
    imagenet = {"mean": torch.tensor(IMAGENET_MEAN).view(3, 1, 1), "std": torch.tensor(IMAGENET_STD).view(3, 1, 1)}
    stats = {**stats, **{key: dict(imagenet) for key in inputs if key != OBS_STATE}}
    return (policy, *make_act_pre_post_processors(config, dataset_stats=stats))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lerobot_policy_conceptact.export", description=__doc__.splitlines()[0]
    )
    parser.add_argument("checkpoint", help="a conceptact run directory, training checkpoint or policy directory")
    parser.add_argument("out", help="new directory for the LeRobot-format policy")
    args = parser.parse_args(argv)
    print(f"wrote {export(args.checkpoint, args.out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
