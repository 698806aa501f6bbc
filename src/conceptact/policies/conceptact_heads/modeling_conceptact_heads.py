"""ConceptACT-Heads: concept supervision as auxiliary classification, no change to the information flow.

The paper's ablation: it gives the same concept signal as ConceptACT but reads it off the first encoder
output token (the latent token, which attends to every modality) with one MLP per class.
"""

from __future__ import annotations

from torch import Tensor, nn

from conceptact.policies.act.modeling_act import ACT, ACTOutput
from conceptact.policies.common.concept_policy import ConceptPolicy
from conceptact.policies.conceptact_heads.configuration_conceptact_heads import ConceptACTHeadsConfig


class ConceptACTHeadsPolicy(ConceptPolicy):
    config_class = ConceptACTHeadsConfig
    name = "conceptact-heads"

    def _build_model(self) -> ConceptACTHeads:
        return ConceptACTHeads(self.config)

    def _concept_outputs(self, out: ACTOutput) -> tuple[list[Tensor], str]:
        return out.concepts["logits"], "logits"


class ConceptACTHeads(ACT):
    """ACT; the heads read memory[:, 0] (B, D) → logits (B, C_j), only when concepts are asked for."""

    def __init__(self, config: ConceptACTHeadsConfig):
        super().__init__(config)
        d, h = config.dim_model, config.concept_hidden_dim
        self.concept_heads = nn.ModuleList(
            nn.Sequential(nn.Linear(d, h), nn.ReLU(), nn.Dropout(config.concept_dropout), nn.Linear(h, n))
            for n in config.schema.sizes
        )

    def encode(self, tokens: Tensor, pos: Tensor, want_concepts: bool) -> tuple[Tensor, dict[str, list[Tensor]]]:
        memory = self.encoder(tokens, pos=pos)  # (B, S, D)
        if not want_concepts:
            return memory, {}
        first = memory[:, 0]  # (B, D)
        return memory, {"logits": [head(first) for head in self.concept_heads]}
