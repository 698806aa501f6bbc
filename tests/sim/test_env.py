"""The gymnasium interface: spaces, units, seeding, registration, truncation and termination."""

import gymnasium as gym
import numpy as np
import pytest

from conceptact.constants import OBS_STATE, image_key
from conceptact.sim.env import ENV_IDS, make_env, register_envs


@pytest.fixture(scope="module")
def camera_env():
    env = make_env("sorting", image_size=(48, 64))
    yield env
    env.close()


def test_observation_and_action_contract(camera_env):
    env = camera_env
    obs, info = env.reset(seed=3, options={"config": "cylinder-blue-1"})
    assert set(obs) == {OBS_STATE, image_key("scene"), image_key("wrist")}
    assert obs[OBS_STATE].dtype == np.float32 and obs[OBS_STATE].shape == (6,)
    for cam in ("scene", "wrist"):
        img = obs[image_key(cam)]
        assert img.dtype == np.uint8 and img.shape == (48, 64, 3) and img.std() > 5  # not a blank frame
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == (6,) and env.action_space.high[5] == 100.0
    assert 0.0 <= obs[OBS_STATE][5] <= 100.0
    assert info["config_id"] == "cylinder-blue-1" and info["score"] == 0 and info["max_score"] == 3
    assert info["description"] == "Pick up the blue cylinder at location 1 and place it in area B"  # prose
    assert info["concepts"]["target"] == "B"


def test_position_control_tracks_degrees(sorting_env):
    env = sorting_env
    obs, _ = env.reset(seed=0, options={"config": "cube-red-1"})
    target = obs[OBS_STATE].copy()
    target[0] += 20.0  # pan 20° left
    target[5] = 90.0  # open the gripper
    for _ in range(30):
        obs, *_ = env.step(target)
    np.testing.assert_allclose(obs[OBS_STATE][[0, 5]], target[[0, 5]], atol=1.0)


def test_reset_is_seeded(sorting_env):
    a, _ = sorting_env.reset(seed=7)
    pos_a = sorting_env.scene.object_states()[0].pos
    b, _ = sorting_env.reset(seed=7)
    assert sorting_env.scene.object_states()[0].pos == pos_a
    np.testing.assert_array_equal(a[OBS_STATE], b[OBS_STATE])
    sorting_env.reset(seed=8)
    assert sorting_env.scene.object_states()[0].pos != pos_a


def test_split_restricts_random_configs():
    env = make_env("sorting", cameras=(), split="eval")
    ids = {env.reset(seed=s)[1]["config_id"] for s in range(30)}
    assert ids <= {c.id for c in env.task.configurations_for("eval")} and len(ids) > 3


def test_truncation_and_unknown_config():
    env = make_env("sorting", cameras=(), max_episode_steps=5)
    obs, _ = env.reset(seed=0)
    flags = [env.step(obs[OBS_STATE])[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(KeyError, match="no configuration"):
        env.reset(options={"config": "nope"})


def test_registered_ids():
    register_envs()
    env = gym.make(ENV_IDS["ordering"], cameras=("scene",), image_size=(24, 32))
    obs, info = env.reset(seed=0)
    assert obs[image_key("scene")].shape == (24, 32, 3) and info["max_score"] == 6
    env.close()


def test_collecting_then_importing_torchvision_in_one_process_does_not_crash(tmp_path):
    """Rendering (Mesa's EGL, its own LLVM) before torchvision's first import (triton, another LLVM) segfaulted
    a collect-then-train process; a fresh interpreter, since pytest has imported torchvision already.
    """
    import subprocess
    import sys

    script = (
        "import sys\n"
        "from conceptact.sim.collect import collect_demonstrations\n"
        "collect_demonstrations('sorting', sys.argv[1], configs=['cube-green-1'], video_codec='h264', progress=False)\n"
        "import torchvision\n"
        "print('trained next')\n"
    )
    run = subprocess.run([sys.executable, "-c", script, str(tmp_path / "ds")], capture_output=True, text=True)
    assert run.returncode == 0 and "trained next" in run.stdout, (run.returncode, run.stderr[-2000:])
