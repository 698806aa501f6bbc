"""Where a policy looks: the chunk's change when the images, or the state, come from another episode."""

import numpy as np
import pytest
import torch

from conceptact.constants import OBS_STATE
from conceptact.evaluation.reach import (
    LOOKS_AWAY_BELOW,
    as_metrics,
    from_metrics,
    reach_markdown,
    swap_partners,
    vision_reach,
)

CAM = "observation.images.scene"


class ReadsOne:
    """A chunk that is a fixed function of one input only: the state, or the image's mean brightness."""

    def __init__(self, source: str):
        self.source = source

    def predict_chunk(self, obs: dict) -> torch.Tensor:
        if self.source == "state":
            x = torch.as_tensor(obs[OBS_STATE], dtype=torch.float32)
        else:
            x = torch.as_tensor(obs[CAM], dtype=torch.float32).mean(dim=(1, 2, 3)).unsqueeze(1).repeat(1, 2)
        return torch.stack([x, 2 * x, 3 * x], dim=1)  # (N, T=3, A)


def observations(episodes: int = 3, phases: int = 4) -> dict:
    rng = np.random.default_rng(0)
    n = episodes * phases
    return {OBS_STATE: rng.normal(size=(n, 2)), CAM: rng.integers(0, 255, size=(n, 8, 8, 3)).astype(np.uint8)}


def test_partners_are_the_same_phase_of_the_next_episode():
    np.testing.assert_array_equal(swap_partners(8), [4, 5, 6, 7, 0, 1, 2, 3])
    with pytest.raises(ValueError, match="at least two"):
        swap_partners(4)
    with pytest.raises(ValueError, match="whole episodes"):
        swap_partners(10)


@pytest.mark.parametrize("source, other", [("state", "images"), ("images", "state")])
def test_a_policy_that_reads_one_input_reaches_only_through_it(source, other):
    reach = vision_reach(ReadsOne(source), observations())
    for part in ("all", "first"):
        assert reach[part][other] == 0.0
        assert reach[part][source] > 0.5  # independent draws differ about as much as the chunks spread
        assert reach[part]["spread"] > 0


def test_a_swap_that_changes_nothing_reaches_nothing():
    obs = observations()
    phases = 4
    for k in obs:  # every episode the same: a swap hands the chunk its own inputs back
        obs[k] = np.concatenate([obs[k][:phases]] * 3)
    reach = vision_reach(ReadsOne("images"), obs)
    assert reach["all"]["images"] == reach["all"]["state"] == 0.0


def test_the_summary_warns_only_for_a_policy_that_looks_away():
    looks = {"first": {"images": 1.02, "state": 0.55, "spread": 3.0}}
    away = {"first": {"images": LOOKS_AWAY_BELOW - 0.03, "state": 0.85, "spread": 3.0}}
    text = "\n".join(reach_markdown({"act": away, "conceptact": looks}))
    assert "act images 0.67, state 0.85" in text and "conceptact images 1.02" in text
    assert "**act looks little at the images**" in text and "conceptact looks little" not in text
    assert reach_markdown({}) == []


def test_a_training_record_carries_the_reach_and_gives_it_back():
    reach = vision_reach(ReadsOne("state"), observations())
    record = {"step": 500, "loss": 0.2, **as_metrics(reach)}
    assert record["reach/images_first"] == reach["first"]["images"] and "reach/spread_all" in record
    assert from_metrics(record) == reach
    assert from_metrics({"step": 500, "loss": 0.2}) is None
