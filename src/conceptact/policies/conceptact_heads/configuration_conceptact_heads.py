"""ConceptACT-Heads (paper appendix A, the ablation): ACT plus MLP concept heads on the first encoder token."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from conceptact.policies.act.configuration_act import ACTConfig
from conceptact.policies.common.concept_config import ConceptConfigMixin


@dataclass
class ConceptACTHeadsConfig(ConceptConfigMixin, ACTConfig):
    type: ClassVar[str] = "conceptact-heads"

    concept_schema: Any = None  # ordered classes with named values, as ConceptACTConfig
    concept_hidden_dim: int = 128  # d_concept of Linear_h (paper table: "Concept dimension 128")
    concept_dropout: float = 0.2
    concept_weight: float = 0.2  # λ_concept (after the ramp below, when one is set)
    # λ schedule (ConceptConfigMixin.concept_weight_at): λ starts at `concept_weight_start` and moves linearly
    # to `concept_weight` between training steps `concept_weight_ramp` = (first, last). None: λ constant.
    concept_weight_start: float | None = None
    concept_weight_ramp: tuple[int, int] | None = None
    label_smoothing: float = 0.1  # ε

    def __post_init__(self) -> None:
        super().__post_init__()
        self._validate_concepts()
        if self.concept_hidden_dim < 1:
            raise ValueError(f"{type(self).__name__}.concept_hidden_dim={self.concept_hidden_dim}: must be ≥ 1")
