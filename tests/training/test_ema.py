"""The weight average (``ema_decay``): its arithmetic, what checkpoints and evaluations hold, and exact resumes."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from conceptact.policies import load_policy
from conceptact.training import TrainConfig, load_run_config, train
from conceptact.training import trainer as trainer_module
from conceptact.training.checkpoint import load_training_state
from conceptact.training.config import TRAIN_PRESETS
from conceptact.training.ema import ema_decay_at

from .conftest import tiny_config
from .test_stopping import FakeEval


def _policy_at(run, step):
    return load_policy(run / "checkpoints" / f"{step:07d}" / "pretrained_model").state_dict()


def _state_at(run, step):
    return load_training_state(run / "checkpoints" / f"{step:07d}")


def _floats(state):
    return {k: v.detach().clone() for k, v in state.items() if v.is_floating_point()}


def test_the_average_is_the_hand_computed_one_over_three_steps(dataset, tmp_path, monkeypatch):
    snapshots = []  # the raw weights before the first step and after each
    real = trainer_module.train_step

    def step(model, policy, *args, **kwargs):
        if not snapshots:
            snapshots.append(_floats(policy.state_dict()))
        out = real(model, policy, *args, **kwargs)
        snapshots.append(_floats(policy.state_dict()))
        return out

    monkeypatch.setattr(trainer_module, "train_step", step)
    decay = 0.15  # the warm-up (0.1 at the first update) and the cap (0.15 after) both act
    run = tmp_path / "run"
    train(tiny_config(dataset, run, steps=3, save_every=3, ema_decay=decay))
    assert [ema_decay_at(decay, t) for t in range(3)] == pytest.approx([0.1, 0.15, 0.15])
    expected = {k: v.clone() for k, v in snapshots[0].items()}
    for t, weights in enumerate(snapshots[1:]):
        d = ema_decay_at(decay, t)
        expected = {k: d * expected[k] + (1 - d) * weights[k] for k in expected}
    saved, state = _policy_at(run, 3), _state_at(run, 3)
    raw = state["raw_policy"]
    moved = 0
    for key, value in expected.items():
        torch.testing.assert_close(saved[key], value, rtol=1e-5, atol=1e-6, msg=key)
        assert torch.equal(raw[key], snapshots[-1][key]), key  # the optimiser's weights, kept to resume
        moved += not torch.allclose(raw[key], value)
    assert moved > 0  # the average is not the last weights
    assert state["ema"] == {"decay": decay, "updates": 3}


def test_periodic_evaluations_and_validation_run_the_average(dataset, tmp_path, monkeypatch):
    seen = {}

    def evaluate(policy, cfg, data):
        seen["weights"] = _floats(policy.state_dict())
        return FakeEval(policy)

    real_validate = trainer_module.validate

    def validate(policy, *args):
        seen["validated"] = _floats(policy.state_dict())
        return real_validate(policy, *args)

    monkeypatch.setattr(trainer_module, "evaluate_in_sim", evaluate)
    monkeypatch.setattr(trainer_module, "validate", validate)
    run = tmp_path / "run"
    train(tiny_config(dataset, run, steps=3, save_every=3, val_every=3, eval_every=3, ema_decay=0.5))
    saved = _policy_at(run, 3)
    for weights in (seen["weights"], seen["validated"]):
        assert all(torch.equal(weights[k], saved[k]) for k in weights)
    raw = _state_at(run, 3)["raw_policy"]
    assert any(not torch.equal(raw[k], saved[k]) for k in seen["weights"])


@pytest.mark.parametrize("decay", [0.0, 0.9])
def test_resume_keeps_the_raw_weights_and_the_average_exact(dataset, tmp_path, decay):
    policy = {**tiny_config(dataset, "x").policy, "dropout": 0.1}
    straight = tmp_path / "a"
    train(tiny_config(dataset, straight, policy=policy, ema_decay=decay))
    first = tiny_config(dataset, tmp_path / "b", steps=3, policy=policy, ema_decay=decay)
    train(first)
    saved, policy_dict = load_run_config(tmp_path / "b")
    saved.steps = 6
    train(saved, resume=True, policy_config_dict=policy_dict)
    a, b = _policy_at(straight, 6), _policy_at(tmp_path / "b", 6)
    assert all(torch.equal(a[k], b[k]) for k in a)
    if decay:
        ra, rb = _state_at(straight, 6)["raw_policy"], _state_at(tmp_path / "b", 6)["raw_policy"]
        assert all(torch.equal(ra[k], rb[k]) for k in ra)


KILLED = """
import os, signal, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from conceptact.training import trainer
from tests.training.conftest import tiny_config
real, calls = trainer.train_step, []
def step(*args, **kwargs):
    calls.append(1)
    if len(calls) == 5:
        os.kill(os.getpid(), signal.SIGKILL)  # no handler, no checkpoint: the last one is step 3's
    return real(*args, **kwargs)
trainer.train_step = step
trainer.train(tiny_config(Path({dataset!r}), Path({out!r}), ema_decay=0.8))
"""


def test_a_run_killed_outright_resumes_to_the_uninterrupted_average(dataset, tmp_path):
    straight = tmp_path / "straight"
    train(tiny_config(dataset, straight, ema_decay=0.8))
    run = tmp_path / "killed"
    root = str(Path(__file__).resolve().parents[2])
    script = KILLED.format(root=root, dataset=str(dataset), out=str(run))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == -signal.SIGKILL, done.stderr[-2000:]
    assert (run / "checkpoints" / "last").read_text() == "0000003"
    saved, policy_dict = load_run_config(run)
    train(saved, resume=True, policy_config_dict=policy_dict)
    a, b = _policy_at(straight, 6), _policy_at(run, 6)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_runs_saved_before_the_average_load_and_resume_as_before(dataset, tmp_path, monkeypatch):
    run = tmp_path / "old"
    train(tiny_config(dataset, run, steps=3))
    config = (run / "config.json").read_text()
    assert '"ema_decay": 0.0' in config
    (run / "config.json").write_text(config.replace('"ema_decay": 0.0,', ""))  # as an older version wrote it
    preset = tiny_config(dataset, run).preset
    monkeypatch.setitem(TRAIN_PRESETS, preset, {**TRAIN_PRESETS[preset], "ema_decay": 0.999})
    saved, policy_dict = load_run_config(run)
    assert saved.ema_decay == 0.0  # trained without one, whatever the preset says now
    state = _state_at(run, 3)
    assert "ema" not in state and "raw_policy" not in state
    saved.steps = 4
    assert train(saved, resume=True, policy_config_dict=policy_dict).step == 4
    saved.ema_decay, saved.steps = 0.9, 5  # an average cannot start from a checkpoint that has none
    with pytest.raises(ValueError, match="without a weight average"):
        train(saved, resume=True, policy_config_dict=policy_dict)
    with pytest.raises(ValueError, match="ema_decay=1.0"):
        TrainConfig(ema_decay=1.0)


def test_a_preset_can_carry_the_average_and_an_explicit_value_wins(monkeypatch):
    assert TrainConfig(preset="cpu").ema_decay == TRAIN_PRESETS["cpu"]["ema_decay"] == 0.0
    monkeypatch.setitem(TRAIN_PRESETS, "cpu", {**TRAIN_PRESETS["cpu"], "ema_decay": 0.999})
    assert TrainConfig(preset="cpu").ema_decay == 0.999
    assert TrainConfig(preset="cpu", ema_decay=0.0).ema_decay == 0.0
    assert TrainConfig(preset="paper").ema_decay == 0.0
