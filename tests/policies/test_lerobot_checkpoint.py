"""LeRobot-plugin checkpoints load without LeRobot (what `conceptact eval --checkpoint <LeRobot dir>` uses)."""

import json

import pytest
import torch
from safetensors.torch import save_file

from conceptact.policies import load_policy
from conceptact.policies.common.pretrained import CheckpointError
from conceptact.policies.lerobot_checkpoint import is_lerobot_checkpoint
from conceptact.training.checkpoint import resolve_policy_dir
from tests.evaluation.conftest import tiny_policy


def _write_lerobot_layout(policy, root):
    """The files lerobot-train writes for the plugin: LeRobot config fields, inner.* weights, normaliser stats."""
    cfg = policy.config
    directory = root / "checkpoints" / "000004" / "pretrained_model"
    directory.mkdir(parents=True)
    (root / "checkpoints" / "last").symlink_to("000004")
    inputs = {"observation.state": {"type": "STATE", "shape": [cfg.state_dim]}}
    for cam in cfg.cameras:
        inputs[f"observation.images.{cam}"] = {"type": "VISUAL", "shape": [3, *cfg.image_size]}
    overrides = {
        k: v
        for k, v in cfg.to_dict().items()
        if k not in ("type", "state_dim", "action_dim", "cameras", "image_size", "concept_schema")
    }
    config = {
        "type": "conceptact",
        "input_features": inputs,
        "output_features": {"action": {"type": "ACTION", "shape": [cfg.action_dim]}},
        "preset": "paper",
        "overrides": overrides,
        "concept_schema": {c.name: list(c.values) for c in cfg.concept_schema.classes},
    }
    (directory / "config.json").write_text(json.dumps(config))
    save_file(
        {f"inner.model.{k}": v.contiguous() for k, v in policy.model.state_dict().items()},
        directory / "model.safetensors",
    )
    stats = {
        "observation.state.mean": torch.randn(cfg.state_dim),
        "observation.state.std": torch.rand(cfg.state_dim) + 0.5,
        "action.mean": torch.randn(cfg.action_dim),
        "action.std": torch.rand(cfg.action_dim) + 0.5,
        "observation.state.min": torch.zeros(cfg.state_dim),
    }
    save_file(stats, directory / "policy_preprocessor_step_3_normalizer_processor.safetensors")
    return directory, stats


def test_a_lerobot_output_dir_loads_as_the_policy_it_holds(tmp_path):
    policy = tiny_policy("conceptact")
    directory, stats = _write_lerobot_layout(policy, tmp_path / "out")
    assert resolve_policy_dir(tmp_path / "out").resolve() == directory and is_lerobot_checkpoint(directory)
    loaded = load_policy(resolve_policy_dir(tmp_path / "out"))
    assert type(loaded) is type(policy) and loaded.config == policy.config
    for name, value in policy.model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[name], value)
    torch.testing.assert_close(loaded.processor.stats["action"]["std"], stats["action.std"])
    torch.testing.assert_close(loaded.processor.stats["observation.state"]["mean"], stats["observation.state.mean"])


def test_missing_normaliser_statistics_are_named(tmp_path):
    directory, _ = _write_lerobot_layout(tiny_policy("conceptact"), tmp_path / "out")
    next(directory.glob("policy_preprocessor_*")).unlink()
    with pytest.raises(CheckpointError, match="policy_preprocessor_step_\\*_normalizer_processor.safetensors"):
        load_policy(directory)
