"""What the concept methods share on top of ACT: the concept loss in training, concept probabilities as a
diagnostic at inference (``predict_concepts``, ``last_concepts``). Plain ACT knows nothing of concepts.

A concept method says where its concept outputs are (``_concept_outputs``: the per-class tensors the
network returns, and whether they are logits or probabilities); the rest is here.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from conceptact.policies.act.modeling_act import ACTOutput, ACTPolicy
from conceptact.policies.common.concept_loss import concept_loss, record_concept_metrics


class ConceptPolicy(ACTPolicy):
    """ACT + λ·concept loss; concepts are read from the batch in training only, never at deployment."""

    def _concept_outputs(self, out: ACTOutput) -> tuple[list[Tensor], str]:
        """K per-class tensors (B, C_j) from the network's outputs, and their kind: "logits" or "probs"."""
        raise NotImplementedError

    def forward(self, batch: Mapping[str, object]) -> tuple[Tensor, dict[str, float]]:
        loss, metrics, out = self._act_loss(batch, want_concepts=True)
        schema = self.config.schema
        targets = self.processor.concepts(batch, schema, self.device)  # (B, K)
        scores, kind = self._concept_outputs(out)
        total, per_class = concept_loss(scores, targets, self.config.label_smoothing, kind)
        record_concept_metrics(metrics, schema, total, per_class, scores, targets)
        weight = self.config.concept_weight_at(self.training_step)
        loss = loss + weight * total
        metrics["concept_weight"] = weight
        metrics["loss"] = float(loss.detach())
        return loss, metrics

    def reset(self) -> None:
        """Also forget the last concept prediction."""
        super().reset()
        self.last_concepts: dict[str, Tensor] | None = None

    def select_rows(self, rows: list[int]) -> None:
        super().select_rows(rows)
        if self.last_concepts is not None:
            self.last_concepts = {k: v[rows] for k, v in self.last_concepts.items()}  # each (B', C)

    @torch.no_grad()
    def predict_concepts(self, observation: Mapping[str, object]) -> dict[str, Tensor]:
        """What the policy believes about the episode: {class: (B, C) probabilities}."""
        return self._probabilities(self._infer(observation, want_concepts=True))

    def _probabilities(self, out: ACTOutput) -> dict[str, Tensor]:
        scores, kind = self._concept_outputs(out)
        probs = [torch.softmax(s, dim=-1) for s in scores] if kind == "logits" else scores
        return dict(zip(self.config.schema.names, probs))

    def _query(self, observation: Mapping[str, object], steps: int | None = None) -> Tensor:
        """The chunk, keeping this query's concept probabilities in ``last_concepts`` (diagnostics only)."""
        out = self._infer(observation, steps, want_concepts=True)
        self.last_concepts = self._probabilities(out)
        return self.processor.unnormalize_action(out.actions)
