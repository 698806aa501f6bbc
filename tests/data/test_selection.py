"""Fraction and hold-out selection: deterministic per seed, disjoint, nested fractions."""

from __future__ import annotations

import pytest

from conceptact.data import split_episodes


@pytest.mark.parametrize("seed", [0, 42, 123])
def test_deterministic_and_disjoint(seed):
    train, hold = split_episodes(50, fraction=0.66, holdout=0.2, seed=seed)
    assert (train, hold) == split_episodes(50, fraction=0.66, holdout=0.2, seed=seed)
    assert not set(train) & set(hold)
    assert len(hold) == 10 and len(train) == round(0.66 * 40)
    assert train == sorted(train) and all(0 <= e < 50 for e in train + hold)


def test_seeds_differ():
    assert split_episodes(50, seed=1) != split_episodes(50, seed=2)


def test_holdout_independent_of_fraction_and_fractions_nested():
    splits = [split_episodes(60, fraction=f, holdout=0.2, seed=7) for f in (0.33, 0.5, 0.66, 0.83, 1.0)]
    assert len({tuple(h) for _, h in splits}) == 1
    for (small, _), (big, _) in zip(splits, splits[1:], strict=False):
        assert set(small) < set(big)
    assert sorted(splits[-1][0] + splits[-1][1]) == list(range(60))


def test_edge_cases():
    assert split_episodes(1, holdout=0.2) == ([0], [])
    assert split_episodes(3, holdout=0.01)[1] != []  # at least one held out when asked
    assert split_episodes(10, fraction=0.01, holdout=0.0)[0].__len__() == 1
    for bad in (dict(fraction=0.0), dict(fraction=1.5), dict(holdout=1.0), dict(holdout=-0.1)):
        with pytest.raises(ValueError):
            split_episodes(10, **bad)
    with pytest.raises(ValueError, match="num_episodes"):
        split_episodes(0)
