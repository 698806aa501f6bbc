"""Concept losses and metrics shared by ConceptACT and ConceptACT-Heads.

Targets are (B, K) value indices with −1 for "unknown": those entries drop out of that class's mean (the
paper's episode-level annotations may be incomplete). A class with no known target in the batch adds 0.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from conceptact.constants import UNKNOWN_CONCEPT


def smoothed_targets(target: Tensor, num_values: int, epsilon: float) -> Tensor:
    """(B,) indices → (B, C) distribution q: 1 − ε + ε/C on the true value, ε/C elsewhere (paper eq. q_k)."""
    q = torch.full((target.shape[0], num_values), epsilon / num_values, device=target.device)
    q.scatter_(1, target.clamp_min(0)[:, None], 1.0 - epsilon + epsilon / num_values)
    return q


def concept_loss(scores: list[Tensor], targets: Tensor, epsilon: float, kind: str) -> tuple[Tensor, list[Tensor]]:
    """Sum over classes of the mean per-sample loss; also returns each class's loss.

    kind ``"logits"``: cross-entropy of softmax(scores) against smoothed targets (the paper's formula, also used
    on the mean-pooled attention). kind ``"probs"``: −Σ q log p, for scores that already are distributions.
    """
    per_class = []
    for j, s in enumerate(scores):  # s: (B, C_j)
        t = targets[:, j]
        known = t != UNKNOWN_CONCEPT
        if not bool(known.any()):
            per_class.append(s.sum() * 0.0)  # keeps the graph, contributes nothing
            continue
        q = smoothed_targets(t[known], s.shape[1], epsilon)
        if kind == "logits":
            logp = F.log_softmax(s[known], dim=-1)
        elif kind == "probs":
            logp = s[known].clamp_min(1e-8).log()
        else:
            raise ValueError(f"concept loss kind {kind!r}: expected 'logits' or 'probs'")
        per_class.append(-(q * logp).sum(-1).mean())
    return torch.stack(per_class).sum(), per_class


def concept_accuracy(probs: list[Tensor], targets: Tensor) -> list[float]:
    """Per-class top-1 accuracy over known targets (nan when a class has none in the batch)."""
    out = []
    for j, p in enumerate(probs):
        known = targets[:, j] != UNKNOWN_CONCEPT
        if not bool(known.any()):
            out.append(float("nan"))
        else:
            out.append(float((p[known].argmax(-1) == targets[known, j]).float().mean()))
    return out


def record_concept_metrics(
    metrics: dict[str, float], schema, total: Tensor, per_class: list[Tensor], scores: list[Tensor], targets: Tensor
) -> None:
    """The concept entries every concept policy logs: total loss, per-class loss and accuracy."""
    metrics["concept_loss"] = float(total.detach())
    for cls, loss_j, acc in zip(schema.classes, per_class, concept_accuracy(scores, targets)):
        metrics[f"concept_loss/{cls.name}"] = float(loss_j.detach())
        metrics[f"concept_acc/{cls.name}"] = acc
