"""conceptact.stats against hand computation, scipy, and the coverage a 95 % interval promises."""

import numpy as np
import pytest

from conceptact import stats


def test_probability_of_improvement_counts_ties_half_and_averages_tasks():
    x = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])  # 3 runs, 2 tasks
    y = np.array([[2.0, 0.0], [2.0, 1.0]])  # 2 runs
    # task 0: of 6 pairs 2 wins, 2 ties → (2 + 1) / 6 = 0.5; task 1: 3 ties, 3 losses → 1.5 / 6 = 0.25
    assert stats.probability_of_improvement(x, y) == pytest.approx(0.375)
    assert stats.probability_of_improvement(y, x) == pytest.approx(1 - 0.375)
    with pytest.raises(ValueError, match="same tasks"):
        stats.probability_of_improvement(x, y[:, :1])


def test_optimality_gap_and_mean_by_hand():
    scores = np.array([[0.5, 1.2], [1.0, 0.0]])
    assert stats.optimality_gap(scores) == pytest.approx((0.5 + 0 + 0 + 1.0) / 4)
    assert stats.optimality_gap(scores, gamma=0.5) == pytest.approx((0 + 0 + 0 + 0.5) / 4)
    assert stats.mean(scores) == pytest.approx(0.675)


@pytest.mark.parametrize("shape", [(10, 2), (7, 3), (5, 1), (3, 3)])
def test_iqm_is_scipys_25_percent_trimmed_mean(shape):
    scipy_stats = pytest.importorskip("scipy.stats")
    scores = np.random.default_rng(1).uniform(size=shape)
    assert stats.iqm(scores) == pytest.approx(scipy_stats.trim_mean(scores, 0.25, axis=None))


def test_bad_scores_are_named():
    with pytest.raises(ValueError, match=r"expected a non-empty \(runs, tasks\) array"):
        stats.mean(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        stats.interval_estimates({"act": np.array([[np.nan]])}, stats.mean)


def test_intervals_cover_the_true_mean_at_about_the_nominal_rate():
    # 300 synthetic studies of 30 runs × 3 tasks with known mean 0.5. The percentile bootstrap runs short of
    # nominal with few runs per stratum (its spread is √((n−1)/n) of the true one: measured 93 % at 30 runs,
    # 89 % at 10); the binomial sd of 300 trials is 1.5 %. [0.89, 0.97] fails a broken interval (one that
    # ignores the strata or mis-scales), not this one.
    rng = np.random.default_rng(0)
    hits = 0
    for trial in range(300):
        scores = rng.normal(0.5, 0.2, size=(30, 3))
        est = stats.interval_estimates({"m": scores}, stats.mean, reps=400, seed=trial)["m"]
        hits += est.ci[0] <= 0.5 <= est.ci[1]
    assert 0.89 <= hits / 300 <= 0.97


def test_resampling_stays_within_each_task():
    scores = np.column_stack([np.zeros(8), np.ones(8)])  # each task constant: every stratified resample too
    est = stats.interval_estimates({"m": scores}, stats.mean, reps=200)["m"]
    assert est.point == 0.5 and est.ci == (0.5, 0.5)


def test_pairs_are_resampled_independently_and_the_seed_fixes_everything():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(size=(10, 2)), rng.uniform(size=(10, 2)) + 0.2
    pairs = {"y>x": (y, x), "x>y": (x, y)}
    a = stats.interval_estimates(pairs, stats.probability_of_improvement, reps=300, seed=7)
    b = stats.interval_estimates(pairs, stats.probability_of_improvement, reps=300, seed=7)
    c = stats.interval_estimates(pairs, stats.probability_of_improvement, reps=300, seed=8)
    assert a == b and a != c
    assert a["y>x"].point == pytest.approx(1 - a["x>y"].point)
    assert a["y>x"].ci[0] < a["y>x"].point < a["y>x"].ci[1]
    assert a["y>x"].to_dict() == {"point": a["y>x"].point, "ci": list(a["y>x"].ci)}
