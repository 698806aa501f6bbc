"""``python -m lerobot_policy_conceptact.export CHECKPOINT OUT``: a ``conceptact train`` checkpoint in
LeRobot's format (config, weights, pre/post-processors with the run's statistics), written by LeRobot's own
savers, so ``from_pretrained``, ``lerobot-eval``, ``lerobot-record --policy.path=OUT`` and ``push_to_hub`` take it.

Every field of the run's resolved policy config goes into ``overrides``: the exported policy is the trained
one exactly, whatever preset it started from.
"""

from __future__ import annotations

import argparse
from pathlib import Path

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
    from lerobot.policies.factory import get_policy_class

    source = resolve_policy_dir(Path(checkpoint))
    ours = load_policy(source)
    cfg = ours.config
    if ours.name not in LEROBOT_TYPE_OF:
        raise ValueError(
            f"{source}: a {ours.name!r} policy; the plugin exports {sorted(LEROBOT_TYPE_OF)} (plain ACT is "
            "LeRobot's own `act` type)"
        )
    kind = LEROBOT_TYPE_OF[ours.name]
    height, width = cfg.image_size
    inputs = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(cfg.state_dim,))}
    for cam in cfg.cameras:
        inputs[image_key(cam)] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, height, width))
    schema = getattr(cfg, "concept_schema", None)
    config = PreTrainedConfig.get_choice_class(kind)(
        input_features=inputs,
        output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(cfg.action_dim,))},
        device="cpu",
        push_to_hub=False,
        overrides={k: v for k, v in cfg.to_dict().items() if k not in ("type", *_FEATURE_FIELDS)},
        concept_schema={c.name: list(c.values) for c in schema.classes} if schema is not None else {},
    )
    policy = get_policy_class(kind)(config)
    policy.inner.model.load_state_dict(ours.model.state_dict())
    stats = {key: dict(ours.processor.stats[key]) for key in (OBS_STATE, ACTION)}
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out}: not empty; choose a new directory for the exported policy")
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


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
