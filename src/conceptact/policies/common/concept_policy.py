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

# Parameter-name prefixes of the shared trunk (see ConceptPolicy.trunk_parameters).
TRUNK_PREFIXES = (
    "model.backbone.",
    "model.image_proj.",
    "model.state_proj.",
    "model.latent_proj.",
    "model.token_pos.",
    "model.encoder.",
    "model.concept_layer.base.",
)


class ConceptPolicy(ACTPolicy):
    """ACT + λ·concept loss; concepts are read from the batch in training only, never at deployment."""

    def _concept_outputs(self, out: ACTOutput) -> tuple[list[Tensor], str]:
        """K per-class tensors (B, C_j) from the network's outputs, and their kind: "logits" or "probs"."""
        raise NotImplementedError

    def forward(self, batch: Mapping[str, object]) -> tuple[Tensor, dict[str, float]]:
        action_loss, total, metrics = self._losses(batch)
        weight = self.config.concept_weight_at(self.training_step)
        loss = action_loss + weight * total
        metrics["concept_weight"] = weight
        metrics["loss"] = float(loss.detach())
        return loss, metrics

    def _losses(self, batch: Mapping[str, object]) -> tuple[Tensor, Tensor, dict[str, float]]:
        """ACT's loss (L1 + β·KL), the concept loss before λ, and their metrics, from one forward pass."""
        loss, metrics, out = self._act_loss(batch, want_concepts=True)
        schema = self.config.schema
        targets = self.processor.concepts(batch, schema, self.device)  # (B, K)
        scores, kind = self._concept_outputs(out)
        total, per_class = concept_loss(scores, targets, self.config.label_smoothing, kind)
        record_concept_metrics(metrics, schema, total, per_class, scores, targets)
        return loss, total, metrics

    def trunk_parameters(self) -> list[Tensor]:
        """The parameters both losses train: the backbone, the token projections and the encoder (the concept
        layer's own encoder layer included, its concept attention and output projection not).
        """
        return [p for n, p in self.named_parameters() if p.requires_grad and n.startswith(TRUNK_PREFIXES)]

    def concept_signal(self, batch: Mapping[str, object]) -> float:
        """``‖∇ λ·L_concept‖ / ‖∇ L_action‖`` over the trunk: how hard the concept loss pushes on the network the
        actions are read from, against the action loss (issue 49's measure; 0 at λ = 0, linear in λ). The
        parameters' ``.grad`` are left as they were.
        """
        action_loss, total, _ = self._losses(batch)
        weight = self.config.concept_weight_at(self.training_step)
        params = self.trunk_parameters()
        g_action = torch.autograd.grad(action_loss, params, retain_graph=True, allow_unused=True)
        g_concept = torch.autograd.grad(total, params, allow_unused=True)

        def norm(grads) -> float:
            return float(torch.sqrt(sum((g.double() ** 2).sum() for g in grads if g is not None)))

        return weight * norm(g_concept) / max(norm(g_action), 1e-12)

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
