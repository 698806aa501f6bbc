"""Does a policy look at the object? How much its action chunk rests on the camera images and how much on the
joint state, on fixed training observations (no rollout).

The draws that miss the object learned to reach from where the arm is rather than from where the object is
(docs/learning.md, "Every draw"). At an episode's first frame only the images can say where the object lies, so
a policy whose first chunk barely moves when the images are swapped for another episode's cannot be reaching
for it. ``make demo`` prints this beside its scores, so a newcomer can tell that kind of failed draw from others.
"""

from __future__ import annotations

import numpy as np

from conceptact.evaluation.sensitivity import FRACTIONS

# On every recorded draw whose first-frame images share was below this, the policy missed half of its grasps or
# more (5 of 5 ACT draws, 0.25–0.68; docs/learning.md, "Every draw", the vision-reach tables). Above it most
# draws grasped ≥ 90 %, not all: looking at the object is needed to reach it, not enough to grasp it.
LOOKS_AWAY_BELOW = 0.7


def swap_partners(n: int, phases: int = len(FRACTIONS)) -> np.ndarray:
    """For each of ``fixed_observations``' rows (episode-major, ``phases`` per episode): the row at the same
    phase of the next picked episode, the last wrapping to the first.
    """
    if n < 2 * phases or n % phases:
        raise ValueError(f"vision reach needs whole episodes of {phases} frames and at least two, got {n} rows")
    return (np.arange(n) + phases) % n


def vision_reach(policy, observations: dict) -> dict[str, dict[str, float]]:
    """{"all": …, "first": …}: over every observation and over episodes' first frames, the mean absolute change
    of the chunk when its images (``images``), or its joint state (``state``), come from the partner row, as a
    share of the unswapped chunks' own spread there (their mean absolute deviation, ``spread``, in the action's
    units). 1.0 means swapping moves the chunk as far as the chunks differ from each other; 0, not at all.
    """
    import torch

    from conceptact.constants import OBS_STATE

    n = len(observations[OBS_STATE])
    other = swap_partners(n)
    images = {k: v[other] if k.startswith("observation.images.") else v for k, v in observations.items()}
    state = {k: v[other] if k == OBS_STATE else v for k, v in observations.items()}
    with torch.no_grad():
        chunks = {
            "free": policy.predict_chunk(observations),
            "images": policy.predict_chunk(images),
            "state": policy.predict_chunk(state),
        }
    out = {}
    for part, rows in (("all", np.arange(n)), ("first", np.arange(0, n, len(FRACTIONS)))):
        free = chunks["free"][rows]
        spread = float((free - free.mean(dim=0)).abs().mean())
        shares = {k: float((chunks[k][rows] - free).abs().mean()) / max(spread, 1e-12) for k in ("images", "state")}
        out[part] = {**{k: round(v, 4) for k, v in shares.items()}, "spread": round(spread, 4)}
    return out


def reach_observations(dataset, episodes: int = 10) -> dict | None:
    """``fixed_observations`` of ``episodes`` episodes spread over ``dataset``, or None where it holds a single
    episode (no other episode to swap with).
    """
    from conceptact.constants import OBS_STATE
    from conceptact.evaluation.sensitivity import fixed_observations

    observations = fixed_observations(dataset, episodes=episodes)
    return observations if len(observations[OBS_STATE]) >= 2 * len(FRACTIONS) else None


PARTS, MEASURES = ("first", "all"), ("images", "state", "spread")


def as_metrics(reach: dict[str, dict[str, float]]) -> dict[str, float]:
    """``vision_reach``'s result as a training record's flat ``reach/{measure}_{part}`` metrics."""
    return {f"reach/{m}_{part}": reach[part][m] for part in PARTS for m in MEASURES}


def from_metrics(record: dict) -> dict[str, dict[str, float]] | None:
    """``as_metrics`` undone: the reach a training record carries, or None where it carries none."""
    if f"reach/images_{PARTS[0]}" not in record:
        return None
    return {part: {m: record[f"reach/{m}_{part}"] for m in MEASURES if f"reach/{m}_{part}" in record} for part in PARTS}


def reach_markdown(reach: dict[str, dict]) -> list[str]:
    """summary.md's lines: each method's first-frame shares, and a warning for one that looks away."""
    if not reach:
        return []
    firsts = ", ".join(
        f"{m} images {r['first']['images']:.2f}, state {r['first']['state']:.2f}" for m, r in reach.items()
    )
    lines = [
        "",
        "Where each policy looks (the first frame of 10 training episodes; how far the first chunk moves when the "
        "images, or the joint state, are swapped for another episode's, as a share of the chunks' spread): "
        f"{firsts}.",
    ]
    for method, r in reach.items():
        if r["first"]["images"] < LOOKS_AWAY_BELOW:
            lines += [
                "",
                f"**{method} looks little at the images** ({r['first']['images']:.2f} < {LOOKS_AWAY_BELOW}): it "
                "reaches from where the arm is, not from where the object is. Every recorded draw below "
                f"{LOOKS_AWAY_BELOW} missed half of its grasps or more; another seed draws again.",
            ]
    return lines
