"""Aggregate metrics with stratified-bootstrap confidence intervals, as the paper reports them.

Scores follow rliable's convention (Agarwal et al. 2021): ``{method: array of shape (runs, tasks)}``,
normalised so that 1 is the best possible score. A *task* is a stratum: the bootstrap resamples runs within
each task column independently, never across columns. Numpy only.

- ``mean``, ``iqm`` (interquartile mean over all runs × tasks), ``optimality_gap`` (mean shortfall below
  ``gamma``), each of one (runs, tasks) array;
- ``probability_of_improvement(x, y)``: per task, P(X > Y) + ½ P(X = Y) from the Mann–Whitney statistic
  over all pairs of runs, averaged over tasks;
- ``interval_estimates``: the point estimate and a percentile interval over ``reps`` stratified bootstrap
  resamples. A pair of arrays (for a two-method metric) is resampled independently, each within its own
  tasks. The generator is ``numpy.random.default_rng(seed)``: the same seed gives the same intervals.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

ScoreArray = np.ndarray  # (runs, tasks)


def _scores(x, name: str = "scores") -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or 0 in a.shape:
        raise ValueError(f"{name}: expected a non-empty (runs, tasks) array, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or infinite scores")
    return a


def mean(scores) -> float:
    """Mean over every run and task (tasks weighted equally: each column has the same number of runs)."""
    return float(_scores(scores).mean())


def iqm(scores) -> float:
    """Interquartile mean: the mean of the middle 50 % of all run × task scores (25 % trimmed each side)."""
    flat = np.sort(_scores(scores).ravel())
    cut = int(0.25 * flat.size)  # as scipy.stats.trim_mean(..., 0.25): whole scores only
    return float(flat[cut : flat.size - cut].mean())


def optimality_gap(scores, gamma: float = 1.0) -> float:
    """Mean amount by which scores fall short of ``gamma`` (scores above it count as reaching it)."""
    return float((gamma - np.minimum(_scores(scores), gamma)).mean())


def probability_of_improvement(x, y) -> float:
    """P(a run of X beats a run of Y on a task), ties counted ½, averaged over tasks."""
    x, y = _scores(x, "x"), _scores(y, "y")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x has {x.shape[1]} tasks and y {y.shape[1]}: they must be scored on the same tasks")
    diff = x[:, None, :] - y[None, :, :]  # (runs_x, runs_y, tasks): every pair of runs, per task
    per_task = (diff > 0).mean(axis=(0, 1)) + 0.5 * (diff == 0).mean(axis=(0, 1))
    return float(per_task.mean())


@dataclass(frozen=True)
class Estimate:
    point: float
    ci: tuple[float, float]

    def to_dict(self) -> dict:
        return {"point": self.point, "ci": [self.ci[0], self.ci[1]]}


def _resample(a: np.ndarray, rng: np.random.Generator, reps: int) -> np.ndarray:
    """(reps, runs, tasks): each task's runs drawn with replacement, independently per task (the strata)."""
    runs, tasks = a.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return np.take_along_axis(np.broadcast_to(a, (reps, runs, tasks)), idx, axis=1)


def interval_estimates(
    score_dict: Mapping[str, ScoreArray | tuple[ScoreArray, ...]],
    metric: Callable[..., float],
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> dict[str, Estimate]:
    """``{key: Estimate}`` for ``metric`` on each entry; an entry is one (runs, tasks) array, or a tuple of
    them for a metric of several (``probability_of_improvement`` takes ``(x, y)``).
    """
    if reps < 1:
        raise ValueError(f"reps={reps}: must be ≥ 1")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence}: expected a value in (0, 1)")
    rng = np.random.default_rng(seed)
    tail = 100.0 * (1.0 - confidence) / 2.0
    out = {}
    for key, value in score_dict.items():  # in the dict's order, so one seed fixes every interval
        arrays = tuple(_scores(a, key) for a in (value if isinstance(value, tuple) else (value,)))
        samples = [_resample(a, rng, reps) for a in arrays]
        stats = np.array([metric(*(s[r] for s in samples)) for r in range(reps)])
        low, high = np.percentile(stats, [tail, 100.0 - tail])
        out[key] = Estimate(float(metric(*arrays)), (float(low), float(high)))
    return out
