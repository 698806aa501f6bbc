"""LeRobot configs for the three policy types: ``conceptact``, ``conceptact_heads``, ``lav_act``.

A LeRobot config holds what LeRobot needs (features, device, hub fields) plus three things of ours: the
``preset`` (``paper`` | ``cpu``), ``overrides`` of any conceptact policy field (``--policy.overrides='{"dim_model":
256}'``), and the concept schema, filled from the dataset when the policy is made for training and saved in
``config.json`` so a deployed policy needs no dataset. The policy config proper is conceptact's own
(``conceptact_config()``), resolved from these and the features; LeRobot's processors normalise state and
action (mean/std), and images are normalised inside, as conceptact's backbone expects.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode
from lerobot.optim.optimizers import AdamWConfig

from conceptact.concepts import ConceptSchema
from conceptact.constants import camera_name
from conceptact.policies import make_config
from conceptact.policies.act.configuration_act import ACTConfig

# The task-string format of the paper's authors' datasets, per simulated task: the fallback when a dataset
# has no meta/concepts.json (`concept_template` replaces it; on LeRobot's command line quote it for YAML:
# --policy.concept_template="'Grasping Color: {color} Shape: {shape}'").
AUTHORS_TEMPLATES = {
    "sorting": "Grasping Color: {color} Shape: {shape} Location: {location} Dropoff: {target}",
}


@dataclass
class _ConceptACTFamilyConfig(PreTrainedConfig):
    method: ClassVar[str]  # conceptact's method name

    preset: str = "paper"
    overrides: dict[str, Any] = field(default_factory=dict)
    concept_template: str = ""  # "" = the authors' format (AUTHORS_TEMPLATES["sorting"])
    concept_schema: dict[str, list[str]] = field(default_factory=dict)  # {class: values}, from the dataset
    # Concept interventions at inference, {class: value | "uniform"} (conceptact eval --intervene's): on
    # lerobot-eval / lerobot-record, --policy.interventions='{"target": "B"}'. ConceptACT only; {}: none.
    interventions: dict[str, str] = field(default_factory=dict)
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # ImageNet normalisation happens inside the policy
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self.shared_config()  # an unknown preset or a misspelt ACT field fails here, naming it

    def shared_config(self):
        """The ACT part of the config (chunk size, learning rates), known before the dataset's concepts are:
        LeRobot asks for the action chunk's delta indices before it makes the policy.
        """
        if self.method == "lav-act" or self.concept_schema:
            return self.conceptact_config()
        act_fields = {f.name for f in dataclasses.fields(ACTConfig)}
        shared = {k: v for k, v in self.overrides.items() if k in act_fields}
        return make_config("act", self.preset, **shared)

    def conceptact_config(self):
        """Conceptact's policy config for these features, preset, overrides and concept schema."""
        derived: dict[str, Any] = {}
        state = self.robot_state_feature
        if state is not None:
            derived["state_dim"] = int(state.shape[0])
        if self.action_feature is not None:
            derived["action_dim"] = int(self.action_feature.shape[0])
        images = self.image_features
        if images:
            derived["cameras"] = tuple(camera_name(k) for k in images)
            derived["image_size"] = tuple(int(v) for v in next(iter(images.values())).shape[-2:])
        if self.concept_schema:
            derived["concept_schema"] = ConceptSchema.from_dict(self.concept_schema)
        return make_config(self.method, self.preset, **{**derived, **self.overrides})

    # --- what LeRobot asks of a config ------------------------------------------------------------------
    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.shared_config().chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamWConfig:
        cfg = self.shared_config()
        return AdamWConfig(lr=cfg.lr, weight_decay=cfg.weight_decay, grad_clip_norm=10.0)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        if not self.image_features:
            raise ValueError(f"policy type {self.type!r} needs at least one camera (observation.images.*)")
        if self.robot_state_feature is None:
            raise ValueError(f"policy type {self.type!r} needs observation.state")
        kinds = {ft.type for ft in self.input_features.values()}
        if FeatureType.ENV in kinds:
            raise ValueError(f"policy type {self.type!r} does not take observation.environment_state")


@PreTrainedConfig.register_subclass("conceptact")
@dataclass
class ConceptACTConfig(_ConceptACTFamilyConfig):
    method: ClassVar[str] = "conceptact"


@PreTrainedConfig.register_subclass("conceptact_heads")
@dataclass
class ConceptACTHeadsConfig(_ConceptACTFamilyConfig):
    method: ClassVar[str] = "conceptact-heads"


@PreTrainedConfig.register_subclass("lav_act")
@dataclass
class LAVACTConfig(_ConceptACTFamilyConfig):
    method: ClassVar[str] = "lav-act"
