"""The chunk's sensitivity to each concept class, on fixed observations from a real (tiny) dataset."""

import numpy as np
import pytest

from conceptact.evaluation.sensitivity import FRACTIONS, concept_sensitivity, fixed_observations

from .conftest import tiny_policy


@pytest.fixture(scope="module")
def observations(tmp_path_factory):
    from conceptact.sim.collect import collect_demonstrations

    path = tmp_path_factory.mktemp("sens") / "sorting"
    collect_demonstrations("sorting", path, configs=["cube-green-1", "cylinder-blue-2"], progress=False)
    return path, fixed_observations(path, episodes=2)


def test_fixed_observations_are_the_named_frames_of_spread_episodes(observations):
    from conceptact.constants import OBS_STATE
    from conceptact.data import LeRobotDataset

    path, obs = observations
    ds = LeRobotDataset(path)
    assert obs[OBS_STATE].shape[0] == 2 * len(FRACTIONS)
    last = ds.episode(1)[OBS_STATE]  # the second pick is the last episode
    np.testing.assert_array_equal(obs[OBS_STATE][4 + 2], last[int(0.5 * (len(last) - 1))])
    cams = [k for k in obs if k.startswith("observation.images.")]
    assert cams and all(obs[k].shape[0] == 8 for k in cams)


def test_a_closed_concept_branch_has_no_reach_and_an_open_one_has_some(observations):
    _, obs = observations
    closed = tiny_policy(concept_proj_init="identity", image_size=(96, 128)).eval()  # W_proj = [I 0 …]: Y = X
    reach = concept_sensitivity(closed, obs)
    assert set(reach) == {"shape", "color", "location", "target"}
    assert all(r["max_abs"] == 0.0 for r in reach.values())
    assert set(reach["target"]["by_value"]) == {"A", "B", "uniform"}
    opened = tiny_policy(concept_proj_init="xavier", image_size=(96, 128)).eval()
    reach = concept_sensitivity(opened, obs)
    assert all(r["max_abs"] > 0 and 0 < r["max_rel_range"] for r in reach.values())
    assert opened.interventions == {}  # left unforced
