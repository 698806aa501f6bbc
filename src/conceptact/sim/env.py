"""Gymnasium environments for the two tasks, with LeRobot-style observation keys and SO-100 units.

Observation: ``observation.state`` float32 (6,) — five joint positions in degrees and the gripper on 0
(closed) – 100 (open) — and ``observation.images.<camera>`` uint8 (H, W, 3) per camera. Action: six joint
targets in the same units, held for one 30 Hz control step. ``info`` carries the running ``score`` (what the
episode would score if it ended now), ``max_score``, ``is_success``, ``config_id``, ``description`` (the
specific task string) and ``concepts``.

``reset(seed=..., options={"config": id})`` places one configuration; without one, a configuration of the
env's ``split`` (all when ``None``) is drawn from the env's seeded generator. ``terminated`` is set once the
score is full (``terminate_on_success``; `collect` turns it off so demonstrations keep their retreat), and
``truncated`` after ``max_episode_steps`` (the task's by default). ``shadows`` is off by default: it halves
the rendering rate on CPU.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from conceptact.constants import OBS_STATE, image_key
from conceptact.sim import ENV_IDS  # noqa: F401  (re-exported)
from conceptact.sim.ik import ArmIK, down_pose
from conceptact.sim.mjcf import CONTROL_HZ, JOINT_NAMES
from conceptact.sim.physics import ACTION_HIGH, ACTION_LOW, Cameras, Scene, from_sim
from conceptact.sim.tasks import Configuration, Split, Task, get_task

CAMERAS = ("scene", "wrist")
DEFAULT_IMAGE_SIZE = (96, 128)  # (height, width)
HOME_SITE = (0.14, 0.0, 0.12)  # grasp site above the workspace centre, gripper down
HOME_GRIPPER = 30.0
STATE_NAMES = list(JOINT_NAMES)


class ConceptActEnv(gym.Env):
    """One task (sorting or ordering) in MuJoCo. See the module docstring for the interface."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str | Task = "sorting",
        rule: str | None = None,
        image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
        cameras: tuple[str, ...] = CAMERAS,
        split: Split | None = None,
        shadows: bool = False,
        terminate_on_success: bool = True,
        max_episode_steps: int | None = None,
        render_mode: str | None = "rgb_array",
        render_size: tuple[int, int] = (480, 640),
    ):
        self.task = task if isinstance(task, Task) else get_task(task, rule)
        self.split = split
        self.cameras = tuple(cameras)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.terminate_on_success = terminate_on_success
        self.max_episode_steps = max_episode_steps or self.task.max_episode_steps
        self.render_mode = render_mode
        self.render_size = render_size
        self.shadows = shadows
        self.scene = Scene(self.task.layout)
        known = [self.scene.model.camera(i).name for i in range(self.scene.model.ncam)]
        unknown = [c for c in self.cameras if c not in known]
        if unknown:
            raise ValueError(f"unknown camera(s) {unknown}; the scene has {known}")
        self._cams = Cameras(self.scene.model, *self.image_size, shadows=shadows) if self.cameras else None
        self._showcase: Cameras | None = None
        self.home_deg = self._home_pose()
        self.observation_space = gym.spaces.Dict(
            {
                OBS_STATE: gym.spaces.Box(-180.0, 180.0, shape=(6,), dtype=np.float32),
                **{
                    image_key(c): gym.spaces.Box(0, 255, shape=(*self.image_size, 3), dtype=np.uint8)
                    for c in self.cameras
                },
            }
        )
        self.action_space = gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self.config: Configuration | None = None
        self.steps = 0

    def _home_pose(self) -> np.ndarray:
        ik = ArmIK(self.scene.model)
        q, _ = ik.solve(None, np.array(HOME_SITE), down_pose(math.pi / 2), iters=200)
        return np.concatenate([np.degrees(q), [HOME_GRIPPER]]).astype(np.float32)

    # --- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        config = options.get("config")
        if config is None:
            choices = self.task.configurations_for(self.split)
            config = choices[int(self.np_random.integers(len(choices)))]
        elif not isinstance(config, Configuration):
            config = self.task.configuration(str(config))
        self.config = config
        start = self.home_deg + self.np_random.uniform(-4.0, 4.0, size=6).astype(np.float32)
        self.scene.reset(start, config.objects, self.np_random)
        self.steps = 0
        return self._obs(), self._info()

    def step(self, action):
        if self.config is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=np.float32).reshape(6)
        self.scene.step(action)
        self.steps += 1
        info = self._info()
        terminated = bool(self.terminate_on_success and info["is_success"])
        truncated = self.steps >= self.max_episode_steps
        return self._obs(), float(info["score"]), terminated, truncated, info

    def render(self) -> np.ndarray:
        """The ``front`` showcase view at ``render_size`` (for videos and pictures; policies never see it)."""
        if self._showcase is None:
            self._showcase = Cameras(self.scene.model, *self.render_size, shadows=True, skybox=True)
        return self._showcase.render(self.scene.data, "front")

    def close(self) -> None:
        for cams in (self._cams, self._showcase):
            if cams is not None:
                cams.close()
        self._cams = self._showcase = None

    # --- helpers ------------------------------------------------------------------------------------
    def score(self) -> int:
        assert self.config is not None
        return self.task.score(self.config, self.scene.object_states())

    def _obs(self) -> dict[str, np.ndarray]:
        obs = {OBS_STATE: from_sim(self.scene.data.qpos[self.scene.qadr])}
        for c in self.cameras:
            obs[image_key(c)] = self._cams.render(self.scene.data, c)
        return obs

    def _info(self) -> dict[str, Any]:
        score = self.score()
        return {
            "score": score,
            "max_score": self.task.max_score,
            "is_success": score == self.task.max_score,
            "config_id": self.config.id,
            "description": self.config.description,
            "concepts": dict(self.config.concepts),
        }


def make_env(task: str = "sorting", **kwargs: Any) -> ConceptActEnv:
    """The env for ``task`` (keyword arguments as ``ConceptActEnv``), without gymnasium's wrappers."""
    return ConceptActEnv(task, **kwargs)


def register_envs() -> None:
    """Register the gymnasium ids (idempotent; ``import conceptact.sim`` already does it)."""
    from conceptact.sim import _register

    _register()
