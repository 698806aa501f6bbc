"""The statistics of each view: probability of improvement per pair and the aggregate metrics with intervals."""

from __future__ import annotations

from collections.abc import Mapping

from conceptact import stats
from conceptact.experiments.report.views import View, _ok, at_steps, score_arrays

METRICS = {"optimality_gap": stats.optimality_gap, "iqm": stats.iqm, "mean": stats.mean}


def metric_estimates(view: View, reps: int, confidence: float, seed: int) -> dict:
    """``{metric: {key: {method: estimate dict}}}`` for optimality gap, IQM and mean."""
    return {
        name: {
            key: _dicts(stats.interval_estimates(scores, fn, reps, confidence, seed))
            for key, scores in view.scores.items()
        }
        for name, fn in METRICS.items()
    }


def comparison_pairs(methods: Mapping[str, str | None]) -> list[tuple[str, str]]:
    """The pairs the paper's table reports: every ConceptACT-Transformer method (a policy of type
    ``conceptact``, e.g. the preset's and the paper-λ variant) over each method of another type, and every
    ConceptACT-Heads over each ACT. A sweep with neither: every method over each one listed after it.
    """
    pairs = [(x, y) for x, p in methods.items() if p == "conceptact" for y, q in methods.items() if q != "conceptact"]
    pairs += [(x, y) for x, p in methods.items() if p == "conceptact-heads" for y, q in methods.items() if q == "act"]
    if pairs:
        return pairs
    order = list(methods)
    return [(x, y) for i, x in enumerate(order) for y in order[i + 1 :]]


def poi_estimates(view: View, pairs: list[tuple[str, str]], reps: int, confidence: float, seed: int) -> dict:
    """``{key: {"X > Y": estimate dict}}`` for each pair whose two methods have scores under ``key``."""
    out = {}
    for key, scores in view.scores.items():
        arrays = {f"{x} > {y}": (scores[x], scores[y]) for x, y in pairs if x in scores and y in scores}
        out[key] = _dicts(stats.interval_estimates(arrays, stats.probability_of_improvement, reps, confidence, seed))
    return out


def poi_per_step(
    rows: list[dict],
    tasks: list[str],
    methods: Mapping[str, object],
    pairs: list[tuple[str, str]],
    reps: int,
    confidence: float,
    seed: int,
) -> dict:
    """``{task: {step: {"X > Y": estimate dict}}}``, each step's strata the fractions evaluated there (steps
    as strings, as report.json writes them). Each task's last step is the *final* view's estimate.
    """
    out = {}
    for task in tasks:
        out[task] = {}
        for step in sorted({r["step"] for r in _ok(rows) if r["task"] == task}):
            view = score_arrays(at_steps(rows, {task: step}), [task], methods)
            if task in view.scores:
                out[task][str(step)] = poi_estimates(view, pairs, reps, confidence, seed)[task]
    return out


def _dicts(estimates: Mapping[str, stats.Estimate]) -> dict:
    return {k: e.to_dict() for k, e in estimates.items()}


def _strata_summary(view: View) -> dict:
    return {
        key: {
            "count": len(strata),
            "strata": [{"task": t, "fraction": f, "step": s} for t, f, s in strata],
            "seeds": view.seeds[key],
        }
        for key, strata in view.strata.items()
    }
