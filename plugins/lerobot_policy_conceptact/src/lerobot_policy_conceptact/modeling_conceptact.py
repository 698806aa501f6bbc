"""LeRobot policies wrapping conceptact's own: ``self.inner`` is a ``conceptact`` policy (same network, same
losses, same inference), so nothing of the model is copied here.

LeRobot's pre-processor hands ``inner`` state and action already normalised (mean/std) and images in
[0, 1]; ``inner``'s own processor therefore carries identity statistics and only resizes images and applies
the ImageNet normalisation its backbone expects. LeRobot's post-processor un-normalises the actions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from conceptact.constants import CONCEPTS
from conceptact.policies import make_policy
from lerobot_policy_conceptact.concept_labels import ConceptLabels
from lerobot_policy_conceptact.configuration_conceptact import (
    AUTHORS_TEMPLATES,
    ConceptACTConfig,
    ConceptACTHeadsConfig,
    LAVACTConfig,
    _ConceptACTFamilyConfig,
)


class _ConceptACTFamily:
    """What the three policy types share (a mixin: LeRobot requires config_class and name on every subclass
    of PreTrainedPolicy, so the shared part is not one).
    """

    def __init__(self, config: _ConceptACTFamilyConfig, dataset_stats=None, dataset_meta=None, **kwargs: Any):
        super().__init__(config)
        config.validate_features()
        self.labels: ConceptLabels | None = None
        if config.method != "lav-act" and dataset_meta is not None:  # made for training: concepts from the data
            self.labels = _labels(config, dataset_meta)
            config.concept_schema = {c.name: list(c.values) for c in self.labels.schema.classes}
        if config.method != "lav-act" and not config.concept_schema:
            raise ValueError(
                f"policy type {config.type!r} trains on concept annotations: make it with the dataset's metadata "
                "(lerobot-train does), or load a trained one with from_pretrained"
            )
        self.inner = make_policy(config.conceptact_config(), stats=None)  # identity stats: see module docstring
        self.inner.intervene(config.interventions)  # InterventionError for a method without a concept pathway

    def get_optim_params(self) -> list[dict]:
        return self.inner.get_optim_params()

    def reset(self) -> None:
        self.inner.reset()

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        if self.labels is not None and CONCEPTS not in batch:
            batch = {**batch, CONCEPTS: self.labels.targets(batch)}
        return self.inner(batch)

    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        return self.inner.predict_chunk(batch)

    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        return self.inner.select_action(batch)


def _labels(config: _ConceptACTFamilyConfig, meta) -> ConceptLabels:
    tasks = [str(t) for t in meta.tasks.index] if getattr(meta, "tasks", None) is not None else []
    template = config.concept_template or AUTHORS_TEMPLATES["sorting"]
    return ConceptLabels.from_dataset(Path(meta.root), meta.total_episodes, tasks, template)


class ConceptACTPolicy(_ConceptACTFamily, PreTrainedPolicy):
    config_class = ConceptACTConfig
    name = "conceptact"


class ConceptACTHeadsPolicy(_ConceptACTFamily, PreTrainedPolicy):
    config_class = ConceptACTHeadsConfig
    name = "conceptact_heads"


class LAVACTPolicy(_ConceptACTFamily, PreTrainedPolicy):
    config_class = LAVACTConfig
    name = "lav_act"
