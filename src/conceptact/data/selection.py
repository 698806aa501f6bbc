"""Episode selection for the paper's studies: a seeded hold-out split and a seeded training fraction.

The hold-out depends only on (num_episodes, holdout, seed), never on ``fraction``, so the validation
loss of the learning-efficiency study is measured on the same episodes at every data fraction. The
training subsets are prefixes of one seeded permutation, so for a fixed seed the 33 % subset is
contained in the 50 % subset and so on (the sample-efficiency curves then differ only by the added
data, not by a different draw).
"""

from __future__ import annotations

import numpy as np


def split_episodes(
    num_episodes: int, fraction: float = 1.0, holdout: float = 0.2, seed: int = 0
) -> tuple[list[int], list[int]]:
    """→ (train episodes, hold-out episodes), both sorted, disjoint, deterministic per seed.

    ``holdout`` is the fraction of all episodes held out (rounded, at least one when > 0 and there are
    ≥ 2 episodes); ``fraction`` is the share of the remaining episodes used for training (rounded, at
    least one).
    """
    if isinstance(num_episodes, bool) or int(num_episodes) != num_episodes or num_episodes < 1:
        raise ValueError(f"num_episodes must be a positive integer, got {num_episodes!r}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout must be in [0, 1), got {holdout!r}")
    n = int(num_episodes)
    order = np.random.default_rng(seed).permutation(n)
    n_hold = int(round(holdout * n))
    if holdout > 0 and n >= 2:
        n_hold = min(max(n_hold, 1), n - 1)
    held, pool = order[:n_hold], order[n_hold:]
    n_train = max(1, int(round(fraction * len(pool))))
    return sorted(int(e) for e in pool[:n_train]), sorted(int(e) for e in held)
