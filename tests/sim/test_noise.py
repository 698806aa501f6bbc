"""Demonstrator noise (``conceptact collect --noise``): the arm executes perturbed targets, the data records the
demonstrator's own, and noise 0 changes nothing.
"""

import hashlib
import json

import numpy as np
import pytest

from conceptact.cli.main import main
from conceptact.constants import ACTION, OBS_STATE
from conceptact.sim.collect import NOISE_STREAM, NOISE_TAU_STEPS, attempt_seeds, record_job
from conceptact.sim.demonstrator import ActionNoise, ScriptedDemonstrator

# cube-green-1, seed 0, job 0 of 1: every 55th recorded action as collected before the noise option existed
# (commit afa984a). Tolerance 1e-3 degrees: the IK's linear algebra may round differently on another CPU.
TODAY_EVERY_55TH = [
    [1.122, 7.518, -10.962, 93.443, 2.47, 33.327],
    [40.196, 50.172, -18.747, 58.576, -1.124, 0.0],
    [-77.817, 17.45, -8.197, 80.748, -1.119, 0.0],
    [-78.788, 16.649, 3.956, 69.395, -1.124, 70.0],
]


class RecordingEnv:
    """The env, keeping every action it was asked to execute."""

    def __init__(self, env):
        self.env, self.executed = env, []

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, action):
        self.executed.append(np.asarray(action, dtype=np.float32).copy())
        return self.env.step(action)


def test_noise_zero_records_what_it_recorded_before(sorting_env):
    columns, failed = record_job(sorting_env, ScriptedDemonstrator(sorting_env), _config(sorting_env), 0, 0, 1)
    assert failed == 0 and len(columns[ACTION]) == 166
    np.testing.assert_allclose(columns[ACTION][::55], TODAY_EVERY_55TH, atol=1e-3)


def test_recorded_actions_differ_from_executed_ones_exactly_by_the_noise(sorting_env):
    env = RecordingEnv(sorting_env)
    columns, failed = record_job(env, ScriptedDemonstrator(env), _config(env), 0, 0, 1, noise_deg=2.0)
    assert failed == 0
    recorded, executed = columns[ACTION], np.stack(env.executed)
    assert recorded.shape == executed.shape
    diff = executed - recorded
    # the arm joints every step, the gripper never
    assert np.all(np.abs(diff[:, :5]) > 0) and np.all(diff[:, 5] == 0)
    # the perturbation is the documented process, drawn from its own stream
    rng_seed, _ = attempt_seeds(0, 0, 1, 0)
    noise = ActionNoise(2.0, np.random.default_rng([*rng_seed, NOISE_STREAM]), NOISE_TAU_STEPS)
    expected = np.stack([noise(a) for a in recorded]) - recorded
    np.testing.assert_allclose(diff, expected, atol=1e-4)
    assert 0.5 < diff[:, :5].std() < 4.0  # of the documented scale (std 2°), correlated so not exact
    # the state follows the executed targets, so the demonstration itself left the noiseless path
    clean, _ = record_job(sorting_env, ScriptedDemonstrator(sorting_env), _config(sorting_env), 0, 0, 1)
    n = min(len(clean[OBS_STATE]), len(columns[OBS_STATE]))
    assert np.abs(clean[OBS_STATE][:n, :5] - columns[OBS_STATE][:n, :5]).max() > 0.5


def test_the_noise_is_an_ornstein_uhlenbeck_process_of_the_given_scale():
    noise = ActionNoise(1.5, np.random.default_rng(0), tau_steps=10.0)
    offsets = np.stack([noise(np.zeros(6, np.float32)) for _ in range(20000)])
    assert np.all(offsets[:, 5] == 0)
    assert offsets[:, :5].std(axis=0) == pytest.approx([1.5] * 5, rel=0.15)
    lag1 = np.corrcoef(offsets[:-1, 0], offsets[1:, 0])[0, 1]
    assert lag1 == pytest.approx(np.exp(-1 / 10), abs=0.03)
    with pytest.raises(ValueError, match="scale_deg"):
        ActionNoise(0.0, np.random.default_rng(0))


def _collect(out, *extra):
    args = ["collect", "--task", "sorting", "--configs", "cube-green-1", "--out", str(out)]
    return main([*args, "--image-size", "24", "32", "--video-codec", "h264", "--no-progress", *extra])


def _digests(root):
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.suffix != ".mp4"  # encoders stamp nothing, but frames may round at edge pixels
    }


def test_collect_noise_zero_is_byte_identical_and_noise_is_recorded_in_the_meta(tmp_path, capsys):
    from conceptact.data import LeRobotDataset

    assert _collect(tmp_path / "plain") == 0
    assert _collect(tmp_path / "zero", "--noise", "0") == 0
    assert _digests(tmp_path / "plain") == _digests(tmp_path / "zero")
    meta = json.loads((tmp_path / "plain" / "meta" / "concepts.json").read_text())
    assert not any(k.startswith("demonstrator_noise") for k in meta.get("source", {}))
    capsys.readouterr()
    assert _collect(tmp_path / "noisy", "--noise", "1.5") == 0
    assert "demonstrator success 100%" in capsys.readouterr().out
    source = LeRobotDataset(tmp_path / "noisy").concepts.source
    assert source["demonstrator_noise_deg"] == "1.5" and "unperturbed" in source["demonstrator_noise"]
    assert _collect(tmp_path / "bad", "--noise", "-1") == 2
    assert "--noise" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_ensure_demonstrations_does_not_reuse_data_of_another_noise(tmp_path, capsys):
    from conceptact.data import LeRobotDataset
    from conceptact.experiments.sweep.collection import ensure_demonstrations

    path = tmp_path / "ds"
    ensure_demonstrations("sorting", path, 1, ["cube-green-1"], progress=False)
    ensure_demonstrations("sorting", path, 1, ["cube-green-1"], progress=False, noise=1.0)
    assert "wrote" in capsys.readouterr().out.splitlines()[-1]  # collected again, not reused
    assert LeRobotDataset(path).concepts.source["demonstrator_noise_deg"] == "1"
    ensure_demonstrations("sorting", path, 1, ["cube-green-1"], progress=False, noise=1.0)
    assert "reusing" in capsys.readouterr().out


def _config(env):
    return env.task.configuration("cube-green-1")


@pytest.mark.parametrize("noise", [-1.0, 10.5, True, "1"])
def test_collect_refuses_a_noise_outside_its_range_before_writing_anything(tmp_path, noise):
    from conceptact.sim.collect import collect_demonstrations

    with pytest.raises(ValueError, match=r"--noise .*: expected degrees between 0 \(off\) and 10"):
        collect_demonstrations("sorting", tmp_path / "out", configs=["cube-green-1"], noise=noise, progress=False)
    assert not (tmp_path / "out").exists()
