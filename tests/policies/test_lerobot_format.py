"""ACT weights in LeRobot's naming: the key table against LeRobot 0.4.4's own ``ACTPolicy.state_dict()``
(names and shapes recorded from it in ``data/lerobot_0.4.4_act_keys.json``), and the round trip."""

import json
from pathlib import Path

import pytest
import torch

from conceptact.policies import make_config, make_policy
from conceptact.policies.act.lerobot_format import VAE_POSITIONS, from_lerobot, to_lerobot

RECORDED = json.loads((Path(__file__).parent / "data" / "lerobot_0.4.4_act_keys.json").read_text())


def _recorded_shape_policy():
    shape = RECORDED["shape"]
    return make_policy(
        make_config(
            "act",
            "paper",
            pretrained_backbone=False,
            dim_model=shape["dim_model"],
            n_heads=shape["n_heads"],
            dim_feedforward=shape["dim_feedforward"],
            chunk_size=shape["chunk_size"],
            state_dim=shape["state_dim"],
            action_dim=shape["state_dim"],
            cameras=tuple(shape["cameras"]),
        )
    )


def test_our_weights_are_lerobots_names_and_shapes_and_back():
    policy = _recorded_shape_policy()
    ours = policy.model.state_dict()
    theirs = to_lerobot(ours, policy.config)
    assert {k: list(v.shape) for k, v in theirs.items()} == RECORDED["keys"]
    back = from_lerobot(theirs)
    assert back.keys() == ours.keys() and all(torch.equal(back[k], ours[k]) for k in ours)


def test_lerobots_vae_position_table_is_ours():
    policy = _recorded_shape_policy()
    table = to_lerobot(policy.model.state_dict(), policy.config)[VAE_POSITIONS]
    torch.testing.assert_close(table[0], policy.model.vae_pos[0], rtol=0, atol=0)
    wrong = {VAE_POSITIONS: table + 0.1}
    with pytest.raises(ValueError, match="vae_encoder_pos_enc"):
        from_lerobot(wrong)


def test_what_lerobot_cannot_hold_is_refused_by_name():
    cnn = make_policy(make_config("act", "cpu"))
    with pytest.raises(ValueError, match="ResNet backbone"):
        to_lerobot(cnn.model.state_dict(), cnn.config)
    with pytest.raises(KeyError, match="model.unknown_head.weight"):
        from_lerobot({"model.unknown_head.weight": torch.zeros(1)})
