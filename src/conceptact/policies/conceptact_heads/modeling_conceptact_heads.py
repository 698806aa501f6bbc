"""ConceptACT-Heads: concept supervision as auxiliary classification, no change to the information flow.

The paper's ablation: it gives the same concept signal as ConceptACT but reads it off the first encoder
output token (the latent token, which attends to every modality) with one MLP per class.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor, nn

from conceptact.policies.act.modeling_act import ACT, ACTOutput, ACTPolicy
from conceptact.policies.common.concept_loss import concept_loss, record_concept_metrics
from conceptact.policies.conceptact_heads.configuration_conceptact_heads import ConceptACTHeadsConfig


class ConceptACTHeadsPolicy(ACTPolicy):
    config_class = ConceptACTHeadsConfig
    name = "conceptact-heads"

    def _build_model(self) -> ConceptACTHeads:
        return ConceptACTHeads(self.config)

    def _auxiliary_loss(self, out: ACTOutput, batch: Mapping[str, object], metrics: dict[str, float]) -> Tensor:
        schema = self.config.schema
        targets = self.processor.concepts(batch, schema, self.device)  # (B, K)
        logits = out.concepts["logits"]  # K × (B, C_j)
        total, per_class = concept_loss(logits, targets, self.config.label_smoothing, "logits")
        record_concept_metrics(metrics, schema, total, per_class, logits, targets)
        return self.config.concept_weight * total

    def _concept_probabilities(self, out: ACTOutput) -> dict[str, Tensor]:
        return {name: torch.softmax(lg, dim=-1) for name, lg in zip(self.config.schema.names, out.concepts["logits"])}

    def _concept_names(self) -> list[str]:
        return self.config.schema.names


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
