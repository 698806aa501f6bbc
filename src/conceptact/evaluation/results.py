"""Evaluation results as plain dataclasses: one ``EpisodeResult`` per rollout, aggregated into ``EvalResult``.

Everything here is JSON-ready (``to_dict``) so ``eval.json``, the trainer's metrics file and ``make demo``'s
summary all read the same numbers. Definitions:

- ``success``: the episode reached the task's full score (3 sorting, 6 ordering).
- ``grasped``: at least one object was lifted clear of the table while held by the fingers at some point
  (the physics flag the scoring itself reads). For sorting this is exactly score ≥ 1; for ordering, whose
  score only counts stacked objects, it separates "never picked anything up" from "picked up but misplaced".
- ``normalized_score``: score / max_score, in [0, 1] (what the rliable statistics consume, SPEC §5).
- Concept predictions are read where the annotator read them, "at the initiation of each episode": at the
  policy's *first query* (``first_concepts``, and ``concept_accuracy`` in eval.json). The last query's
  (``concepts``) comes after the object has left its pickup location, when the location can no longer be
  seen. ``concept_curve`` follows the belief through the episode: per class, the share of steps in each
  tenth of the episode whose current belief (the latest query's argmax) was right.
- ``object_type`` groups episodes for the per-object table (sorting: "red cube"; ordering: the object set),
  and ``outcome`` is the task's account of the final state (sorting: the area the object rests in).
- ``closing_error_mm``: horizontal distance from the grasp site (between the fingertips) to the nearest
  object's centre at the first step the gripper is commanded to close (below half of its opening), or
  ``None`` if it never closes. The scripted demonstrations close within a few mm; a policy that closes
  > 15 mm off pushes the 3 cm object aside (issue 8), so this says *why* an episode missed its grasp.
  ``closing_height_mm`` is the grasp site's height above that object's centre at the same step (closing
  too early, still above the object, is the other way to miss), ``closing_yaw_error_deg`` the angle of the
  fingers' closing direction off the nearest grip the object allows (90°: a rectangle taken by its long
  side, wider than the open gripper).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

CURVE_BINS = 10  # tenths of an episode for concept_curve


def areas_in_order(counts: dict[str, int]) -> dict[str, int]:
    """Where objects ended (``{area: episodes}``) in a fixed order, the areas by name and ``None`` (not placed)
    last, so that tables of different runs read alike.
    """
    return dict(sorted(counts.items(), key=lambda item: (item[0] == "None", item[0])))


@dataclass
class ConceptPrediction:
    """The policy's belief about one concept class at one query of an episode."""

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
    concepts: dict[str, ConceptPrediction] = field(default_factory=dict)  # at the last query; empty for plain ACT
    video: str | None = None
    closing_error_mm: float | None = None
    closing_height_mm: float | None = None
    closing_yaw_error_deg: float | None = None  # the fingers' angle off the object's grip axes at closing
    first_concepts: dict[str, ConceptPrediction] = field(default_factory=dict)  # at the first query
    concept_curve: dict[str, list[float | None]] = field(default_factory=dict)  # class → CURVE_BINS shares right
    object_type: str | None = None
    held_out: bool = False  # the configuration belongs to the held-out split
    outcome: dict[str, Any] = field(default_factory=dict)  # the task's account of the final state
    # Under an intervention: did the outcome follow it (evaluation/interventions.py)? None: nothing to follow.
    followed: bool | None = None

    @property
    def normalized_score(self) -> float:
        return self.score / self.max_score

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["normalized_score"] = self.normalized_score
        for key in ("concepts", "first_concepts"):
            for name, pred in getattr(self, key).items():
                out[key][name]["correct"] = pred.correct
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
    def interventions(self) -> dict[str, str]:
        return dict(self.settings.get("interventions") or {})

    @property
    def followed_rate(self) -> float | None:
        """Share of episodes whose outcome followed the intervention; None without one to follow."""
        judged = [float(e.followed) for e in self.episodes if e.followed is not None]
        return _mean(judged) if judged else None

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

    def concept_accuracy(self, at: Literal["first", "last"] = "first") -> dict[str, float]:
        """Per class: fraction of episodes whose argmax at the ``first`` (or ``last``) query matched the
        configuration (classes the task defines only).
        """
        hits: dict[str, list[float]] = {}
        for e in self.episodes:
            for name, pred in (e.first_concepts if at == "first" else e.concepts).items():
                if pred.correct is not None:
                    hits.setdefault(name, []).append(float(pred.correct))
        return {name: _mean(v) for name, v in hits.items()}

    def concept_curve(self) -> dict[str, Any]:
        """``{"fractions": bin centres, class: mean share right per bin}`` over the episodes (None: no data)."""
        names = list(dict.fromkeys(n for e in self.episodes for n in e.concept_curve))
        if not names:
            return {}
        out: dict[str, Any] = {"fractions": [(b + 0.5) / CURVE_BINS for b in range(CURVE_BINS)]}
        for name in names:
            per_bin = zip(*(e.concept_curve[name] for e in self.episodes if name in e.concept_curve))
            out[name] = [_mean_or_none([v for v in column if v is not None]) for column in per_bin]
        return out

    def per_object(self) -> dict[str, dict[str, Any]]:
        """Per object type: how episodes went (grasp, placed, correct, where the object ended) and what the
        policy read at its first query (counts of each predicted value per class: the confusion row).
        """
        groups: dict[str, list[EpisodeResult]] = {}
        for e in self.episodes:
            groups.setdefault(e.object_type or e.config_id, []).append(e)
        table = {}
        for name, es in groups.items():
            row: dict[str, Any] = {
                "held_out": any(e.held_out for e in es),
                "episodes": len(es),
                "grasp_rate": _mean([float(e.grasped) for e in es]),
                "success_rate": _mean([float(e.success) for e in es]),
                "mean_score": _mean([e.score for e in es]),
                "median_closing_yaw_error_deg": _median(
                    [e.closing_yaw_error_deg for e in es if e.closing_yaw_error_deg is not None]
                ),
            }
            areas = [e.outcome["area"] for e in es if "area" in e.outcome]
            if areas:
                row["placed_rate"] = _mean([float(a is not None) for a in areas])
                row["areas"] = areas_in_order({str(a): areas.count(a) for a in set(areas)})
            if any("positions" in e.outcome for e in es):
                row["position_rates"] = _position_rates(es)
            first: dict[str, dict[str, int]] = {}
            right: dict[str, list[float]] = {}
            for e in es:
                for cls, pred in e.first_concepts.items():
                    counts = first.setdefault(cls, {})
                    counts[pred.value] = counts.get(pred.value, 0) + 1
                    if pred.correct is not None:
                        right.setdefault(cls, []).append(float(pred.correct))
            if first:
                row["first_query"] = first
                row["first_query_accuracy"] = {cls: _mean(v) for cls, v in right.items()}
                row["truth"] = {cls: p.true for cls, p in es[0].first_concepts.items() if p.true is not None}
            table[name] = row
        return table

    def position_rates(self) -> dict[str, float]:
        """Ordering: per stack position, the share of episodes whose right object ended there; and the share
        whose first grasp was the bottom object (``first_pick``). Empty for tasks without stack positions.
        """
        return _position_rates(self.episodes)

    def record(self) -> dict[str, Any]:
        """What a benchmark or the demo keeps of one evaluation: the headline numbers, the first query's concept
        accuracy, the per-object table and (ordering) the stack-position rates.
        """
        out = {**self.summary(), "concept_accuracy": self.concept_accuracy(), "per_object": self.per_object()}
        positions = self.position_rates()
        if positions:
            out["position_rates"] = positions
        return out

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
        intervened = {}
        if self.interventions:  # the score above stays the task's own rule's; the read-out is the forced one
            intervened = {
                "interventions": self.interventions,
                "followed_rate": self.followed_rate,
                "concept_read_out": "intervened: the concept accuracies and first-query readings are the forced "
                "attention, not what the policy read",
            }
        return {
            "task": self.task,
            "rule": self.settings.get("rule"),
            "split": self.split,
            **headline,
            **intervened,
            "per_config": self.per_config(),
            "per_object": self.per_object(),
            "position_rates": self.position_rates(),
            "concept_accuracy_at": "first_query",  # files without this key hold the last query's accuracy
            "concept_accuracy": self.concept_accuracy("first"),
            "concept_accuracy_last_query": self.concept_accuracy("last"),
            "concept_accuracy_curve": self.concept_curve(),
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
        if self.interventions:
            forced = ", ".join(f"{k}={v}" for k, v in self.interventions.items())
            rate = self.followed_rate
            lines.append(
                f"interventions {forced}: followed in {'-' if rate is None else f'{rate:.0%}'} of episodes "
                "(scores above are under the task's own rule)"
            )
            lines.append("the first-query read-out below is the intervened one, not what the policy read")
        acc = self.concept_accuracy()
        if acc:
            lines.append("concept accuracy at the first query: " + ", ".join(f"{k} {v:.0%}" for k, v in acc.items()))
        lines += ["", format_per_object(self.per_object())]
        return "\n".join(lines)


def format_per_object(rows: dict[str, dict[str, Any]]) -> str:
    """The per-object table: outcome counts and the first query's reading of each concept class."""
    width = max([len("object"), *(len(n) + 2 for n in rows)])
    lines = [f"{'object':<{width}}  eps  grasp  placed  correct  grip°  areas     first query (value: episodes)"]
    # sorting: areas = where the object ended (A:n, B:n, None:n); ordering: b/m/t = bottom/middle/top right,
    # f = first pick right
    for name, r in rows.items():
        areas = ", ".join(f"{a}:{n}" for a, n in r.get("areas", {}).items())
        areas = areas or " ".join(f"{k[0]}{v:.0%}" for k, v in r.get("position_rates", {}).items()) or "-"
        placed = r.get("placed_rate")
        first = "; ".join(
            f"{cls} " + " ".join(f"{v}:{n}" for v, n in sorted(counts.items(), key=lambda kv: -kv[1]))
            for cls, counts in r.get("first_query", {}).items()
        )
        grip = r.get("median_closing_yaw_error_deg")
        lines.append(
            f"{name + (' *' if r['held_out'] else ''):<{width}}  {r['episodes']:>3}  {r['grasp_rate']:>5.0%}  "
            f"{'-' if placed is None else f'{placed:.0%}':>6}  {r['success_rate']:>7.0%}  "
            f"{'-' if grip is None else f'{grip:.0f}':>5}  {areas:<8}  {first or '-'}"
        )
    lines.append("* held out; grip°: median angle of the fingers off the object's grip axes at closing")
    return "\n".join(lines)


def _mean(values: list[float]) -> float:
    return float(sum(values) / len(values)) if values else 0.0


def _position_rates(episodes: list[EpisodeResult]) -> dict[str, float]:
    outcomes = [e.outcome for e in episodes if "positions" in e.outcome]
    if not outcomes:
        return {}
    names = list(outcomes[0]["positions"])
    rates = {n: _mean([float(o["positions"][n]["at_position"]) for o in outcomes]) for n in names}
    rates["first_pick"] = _mean([float(o["first_pick_correct"]) for o in outcomes])
    return rates


def _mean_or_none(values: list[float]) -> float | None:
    return _mean(values) if values else None


def _median(values: list[float]) -> float | None:
    if not values:
        return None
    values = sorted(values)
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])
