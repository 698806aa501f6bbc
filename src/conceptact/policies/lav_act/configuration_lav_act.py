"""LAV-ACT (Tripathi et al. 2025, the paper's language-conditioned baseline): ACT + FiLM on the backbone's
features from a frozen embedding of the episode's description. The paper's table: FiLM hidden 512, the
text encoder frozen; everything else is ACT's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from conceptact.policies.act.configuration_act import ACTConfig
from conceptact.policies.lav_act.text_encoder import EMBEDDING_DIMS, TEXT_ENCODERS

DESCRIPTION_MODES = ("specific", "generic")
# The generic description of the paper's sorting task ("Pick up the object and place it in the desired
# zone"); the simulator's tasks carry their own (``sim/tasks.py``), which the trainer fills in.
DEFAULT_GENERIC_DESCRIPTION = "Pick up the object and place it in the correct area"


@dataclass
class LAVACTConfig(ACTConfig):
    type: ClassVar[str] = "lav-act"

    text_encoder: str = "minilm"  # minilm (offline default) | voltron (the paper's; needs hub weights)
    # specific: each episode's own description (the dataset's task string) in training and deployment;
    # generic: one description for every episode, the same at deployment.
    description_mode: str = "specific"
    generic_description: str = DEFAULT_GENERIC_DESCRIPTION
    film_hidden_dim: int = 512

    def __post_init__(self) -> None:
        super().__post_init__()
        owner = type(self).__name__
        if self.text_encoder not in TEXT_ENCODERS:
            raise ValueError(f"{owner}.text_encoder={self.text_encoder!r}: expected one of {list(TEXT_ENCODERS)}")
        if self.description_mode not in DESCRIPTION_MODES:
            raise ValueError(
                f"{owner}.description_mode={self.description_mode!r}: expected one of {list(DESCRIPTION_MODES)}"
            )
        if not str(self.generic_description).strip():
            raise ValueError(f"{owner}.generic_description: must be a non-empty sentence")
        if self.film_hidden_dim < 1:
            raise ValueError(f"{owner}.film_hidden_dim={self.film_hidden_dim}: must be ≥ 1")

    @property
    def embedding_dim(self) -> int:
        return EMBEDDING_DIMS[self.text_encoder]
