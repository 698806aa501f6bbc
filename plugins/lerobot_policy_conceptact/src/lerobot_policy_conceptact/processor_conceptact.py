"""``make_<type>_pre_post_processors``: LeRobot's standard steps (rename, batch, device, normaliser /
unnormaliser, device), so LeRobot's eval and fine-tuning overrides (``rename_map``, device, statistics)
find the steps they look for. Built step by step rather than through a helper newer LeRobot versions
have, so the plugin runs on every LeRobot ≥ 0.4.3.
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_policy_conceptact.configuration_conceptact import _ConceptACTFamilyConfig

Stats = dict[str, dict[str, torch.Tensor]] | None
Pipelines = tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]


def make_pre_post_processors(config: _ConceptACTFamilyConfig, dataset_stats: Stats = None) -> Pipelines:
    features = {**config.input_features, **config.output_features}
    pre = [
        RenameObservationsProcessorStep(rename_map={}),
        AddBatchDimensionProcessorStep(),
        DeviceProcessorStep(device=config.device),
        NormalizerProcessorStep(
            features=features, norm_map=config.normalization_mapping, stats=dataset_stats, device=config.device
        ),
    ]
    post = [
        UnnormalizerProcessorStep(
            features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
        ),
        DeviceProcessorStep(device="cpu"),
    ]
    return (
        PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](steps=pre, name=POLICY_PREPROCESSOR_DEFAULT_NAME),
        PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=post,
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )


# LeRobot looks each up by name: make_{config.type}_pre_post_processors in this module.
make_conceptact_pre_post_processors = make_pre_post_processors
make_conceptact_heads_pre_post_processors = make_pre_post_processors
make_lav_act_pre_post_processors = make_pre_post_processors
