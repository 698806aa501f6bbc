"""Evaluation results as plain dataclasses: one ``EpisodeResult`` per rollout, aggregated into ``EvalResult``.

Everything here is JSON-ready (``to_dict``) so ``eval.json``, the trainer's metrics file and ``make demo``'s
summary all read the same numbers. Definitions:

- ``success``: the episode reached the task's full score (3 sorting, 6 ordering).
- ``grasped``: at least one object was lifted clear of the table while held by the fingers at some point
  (the physics flag the scoring itself reads). For sorting this is exactly score ≥ 1; for ordering, whose
  score only counts stacked objects, it separates "never picked anything up" from "picked up but misplaced".
- ``normalized_score``: score / max_score, in [0, 1] (what the rliable statistics consume, SPEC §5).
- ``closing_error_mm``: horizontal distance from the grasp site (between the fingertips) to the nearest
  object's centre at the first step the gripper is commanded to close (below half of its opening), or
  ``None`` if it never closes. The scripted demonstrations close within a few mm; a policy that closes
  > 15 mm off pushes the 3 cm object aside (issue 8), so this says *why* an episode missed its grasp.
  ``closing_height_mm`` is the grasp site's height above that object's centre at the same step (closing
  too early, still above the object, is the other way to miss).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class ConceptPrediction:
    """The policy's belief about one concept class at its last query of an episode."""

    probs: list[float]  # (C,) probabilities over the class's values
    value: str  # argmax value name
    confidence: float  # probs[argmax]
    true: str | None = None  # the configuration's value, when the task defines this class (never shown to the policy)

    @property
    def correct(self) -> bool | None:
        return None if self.true is None else self.value == self.true


@dataclass
class EpisodeResult:
    episode: int
    config_id: str
    seed: int
    score: int
    max_score: int
    steps: int
    success: bool
    grasped: bool
    concepts: dict[str, ConceptPrediction] = field(default_factory=dict)  # empty for plain ACT
    video: str | None = None
    closing_error_mm: float | None = None
    closing_height_mm: float | None = None

    @property
    def normalized_score(self) -> float:
        return self.score / self.max_score

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["normalized_score"] = self.normalized_score
        for name, pred in self.concepts.items():
            out["concepts"][name]["correct"] = pred.correct
        return out


@dataclass
class EvalResult:
    """All episodes of one evaluation plus the settings that produced them (enough to rerun it)."""

    task: str
    split: str
    settings: dict[str, Any]
    episodes: list[EpisodeResult]
    wall_time_s: float = 0.0

    # --- aggregates --------------------------------------------------------------------------------
    @property
    def n_episodes(self) -> int:
        return len(self.episodes)

    @property
    def max_score(self) -> int:
        return self.episodes[0].max_score if self.episodes else 0

    @property
    def mean_score(self) -> float:
        return _mean([e.score for e in self.episodes])

    @property
    def mean_normalized_score(self) -> float:
        return _mean([e.normalized_score for e in self.episodes])

    @property
    def success_rate(self) -> float:
        return _mean([float(e.success) for e in self.episodes])

    @property
    def grasp_rate(self) -> float:
        return _mean([float(e.grasped) for e in self.episodes])

    @property
    def median_closing_error_mm(self) -> float | None:
        return _median([e.closing_error_mm for e in self.episodes if e.closing_error_mm is not None])

    @property
    def median_closing_height_mm(self) -> float | None:
        return _median([e.closing_height_mm for e in self.episodes if e.closing_height_mm is not None])

    def per_config(self) -> dict[str, dict[str, float]]:
        """{config id: {episodes, mean_score, success_rate}} in first-seen order."""
        groups: dict[str, list[EpisodeResult]] = {}
        for e in self.episodes:
            groups.setdefault(e.config_id, []).append(e)
        return {
            cid: {
                "episodes": len(es),
                "mean_score": _mean([e.score for e in es]),
                "success_rate": _mean([float(e.success) for e in es]),
            }
            for cid, es in groups.items()
        }

    def concept_accuracy(self) -> dict[str, float]:
        """Per class: fraction of episodes whose final argmax matched the configuration (known classes only)."""
        hits: dict[str, list[float]] = {}
        for e in self.episodes:
            for name, pred in e.concepts.items():
                if pred.correct is not None:
                    hits.setdefault(name, []).append(float(pred.correct))
        return {name: _mean(v) for name, v in hits.items()}

    def summary(self) -> dict[str, Any]:
        """The headline numbers (what ``make demo`` and periodic training evaluation record)."""
        return {
            "mean_score": self.mean_score,
            "max_score": self.max_score,
            "mean_normalized_score": self.mean_normalized_score,
            "success_rate": self.success_rate,
            "grasp_rate": self.grasp_rate,
            "episodes": self.n_episodes,
            "median_closing_error_mm": self.median_closing_error_mm,
            "median_closing_height_mm": self.median_closing_height_mm,
        }

    def to_dict(self) -> dict[str, Any]:
        """``eval.json``: headline numbers, per-configuration means, settings, then every episode."""
        headline = self.summary()
        headline["n_episodes"] = headline.pop("episodes")
        return {
            "task": self.task,
            "split": self.split,
            **headline,
            "per_config": self.per_config(),
            "concept_accuracy": self.concept_accuracy(),
            "wall_time_s": self.wall_time_s,
            "settings": dict(self.settings),
            "episodes": [e.to_dict() for e in self.episodes],
        }

    def format_table(self) -> str:
        """Per-configuration scores and the overall mean, as a fixed-width text table."""
        rows = self.per_config()
        width = max([len("configuration"), *(len(c) for c in rows)])
        lines = [f"{'configuration':<{width}}  episodes  mean score  success", "-" * (width + 31)]
        for cid, r in rows.items():
            lines.append(
                f"{cid:<{width}}  {r['episodes']:>8d}  {r['mean_score']:>5.2f} / {self.max_score:<2d} "
                f"{r['success_rate']:>7.0%}"
            )
        lines.append("-" * (width + 31))
        lines.append(
            f"{'mean':<{width}}  {self.n_episodes:>8d}  {self.mean_score:>5.2f} / {self.max_score:<2d} "
            f"{self.success_rate:>7.0%}"
        )
        lines.append(f"grasp rate {self.grasp_rate:.0%}, normalised score {self.mean_normalized_score:.3f}")
        acc = self.concept_accuracy()
        if acc:
            lines.append("concept accuracy: " + ", ".join(f"{k} {v:.0%}" for k, v in acc.items()))
        return "\n".join(lines)


def _mean(values: list[float]) -> float:
    return float(sum(values) / len(values)) if values else 0.0


def _median(values: list[float]) -> float | None:
    if not values:
        return None
    values = sorted(values)
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])
