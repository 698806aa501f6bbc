"""How far each concept class reaches into the actions: the largest change of the action chunk when the class is
forced, on fixed observations (no rollout). The cheap half of the interventions test (docs/interventions.md);
its rollouts are the other half. Issue 49's target reads it: forcing ``target`` must move the chunk by at
least 5 % of a joint's range for the concept branch to count as reaching the actions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FRACTIONS = (0.0, 0.25, 0.5, 0.75)  # where in each picked episode the observations are taken


def fixed_observations(dataset: str | Path, episodes: int = 10) -> dict[str, np.ndarray]:
    """Frames at 0, 25, 50 and 75 % of ``episodes`` episodes spread over the dataset, batched as the env's
    observations are: {key: (N, ...)} with N = 4 × episodes.
    """
    from conceptact.constants import OBS_STATE
    from conceptact.data import LeRobotDataset

    ds = LeRobotDataset(dataset)
    picks = np.linspace(0, ds.num_episodes - 1, min(episodes, ds.num_episodes)).round().astype(int)
    cams = [k for k in ds.features if k.startswith("observation.images.")]
    out: dict[str, list] = {OBS_STATE: [], **{k: [] for k in cams}}
    for ep in picks:
        states = ds.episode(int(ep))[OBS_STATE]
        frames = {k: ds.frames(int(ep), k) for k in cams}
        for frac in FRACTIONS:
            t = int(frac * (len(states) - 1))
            out[OBS_STATE].append(states[t])
            for k in cams:
                out[k].append(frames[k][t])
    return {k: np.stack(v) for k, v in out.items()}


def concept_sensitivity(policy, observations: dict) -> dict[str, dict]:
    """Per class of a ConceptACT policy: the largest change of any chunk entry when the class is forced to any
    of its values or to uniform, in the action's units (``max_abs``) and as a share of that joint's range
    over the unforced chunks (``max_rel_range``), with the largest change per forced value (``by_value``).
    The policy is left unforced.
    """
    from conceptact.policies.common.interventions import UNIFORM

    policy.intervene({})
    free = policy.predict_chunk(observations)  # (N, T, A)
    joint_range = (free.amax(dim=(0, 1)) - free.amin(dim=(0, 1))).clamp_min(1e-6)  # (A,)
    out = {}
    try:
        for cls in policy.config.schema.classes:
            worst, worst_rel, by_value = 0.0, 0.0, {}
            for value in (*cls.values, UNIFORM):
                policy.intervene({cls.name: value})
                per_joint = (policy.predict_chunk(observations) - free).abs().amax(dim=(0, 1))  # (A,)
                by_value[value] = round(float(per_joint.max()), 4)
                worst = max(worst, float(per_joint.max()))
                worst_rel = max(worst_rel, float((per_joint / joint_range).max()))
            out[cls.name] = {"max_abs": round(worst, 4), "max_rel_range": round(worst_rel, 5), "by_value": by_value}
    finally:
        policy.intervene({})
    return out
