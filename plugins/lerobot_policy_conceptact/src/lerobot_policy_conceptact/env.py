"""The simulated benchmark as a LeRobot environment: ``lerobot-eval --env.type=conceptact --env.task=sorting``.

LeRobot's evaluation loop (``lerobot-eval``, and ``lerobot-train --env.type=conceptact --eval_freq=N``) builds
its vectorised envs from an ``EnvConfig``; importing this module registers ours as ``conceptact`` and the gym
ids ``gym_conceptact/sorting`` and ``gym_conceptact/ordering`` (the ``gym_conceptact`` module imports it for
LeRobot versions that import ``gym_<type>`` first). The scenes, the scorer and the configurations are
conceptact's own (``conceptact.sim``); this module only speaks LeRobot's dialect:

- observations: ``agent_pos`` (the six joints, SO-100 units) and ``pixels/<camera>`` (uint8 H×W×3), which
  LeRobot maps to ``observation.state`` and ``observation.images.<camera>``, the keys our datasets use;
- episodes: ``reset(seed=s)`` places configuration ``s mod n`` of the split (held-out ``eval`` by default,
  in ``conceptact tasks show`` order) and seeds the scene with ``s``. ``lerobot-eval --seed=S`` runs episode
  ``i`` with seed ``S + i``, so N ≥ n episodes visit every configuration; ``conceptact eval --seed S`` runs
  episode ``i`` on configuration ``i mod n`` with seed ``S + i``, so the two run the same episodes whenever
  ``S`` is a multiple of ``n`` (LeRobot's default 1000 for sorting's 10 held-out configurations; 0 always);
- scores: the reward is 0 until the episode ends and then the episode's score (sorting 0–3, ordering 0–6),
  so LeRobot's ``avg_sum_reward`` and ``avg_max_reward`` are our mean score (divide by ``max_score`` for
  the normalised one) and ``pc_success`` is our success rate (full score). ``info`` carries the running
  ``score``, ``max_score``, ``is_success``, ``config_id`` and ``concepts`` as ``conceptact.sim`` does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from conceptact.sim.env import CAMERAS, CONTROL_HZ, ConceptActEnv

GYM_NAMESPACE = "gym_conceptact"
TASKS = ("sorting", "ordering")


class LeRobotTaskEnv(gym.Env):
    """One conceptact task with LeRobot's observation keys, seed → configuration and terminal reward."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "sorting",
        rule: str | None = None,
        split: str = "eval",
        observation_height: int = 96,
        observation_width: int = 128,
        episode_length: int | None = None,
        render_mode: str = "rgb_array",
        render_height: int = 480,
        render_width: int = 640,
    ):
        if task not in TASKS:
            raise ValueError(f"--env.task={task!r}: expected one of {list(TASKS)}")
        self.sim = ConceptActEnv(
            task, rule=rule, split=split, image_size=(observation_height, observation_width),
            max_episode_steps=episode_length, render_size=(render_height, render_width),
        )  # fmt: skip
        self.configurations = self.sim.task.configurations_for(split)
        if not self.configurations:
            raise ValueError(f"--env.split={split!r}: task {task!r} has no configurations there")
        self._max_episode_steps = self.sim.max_episode_steps  # what LeRobot's rollout reads
        self.render_mode = render_mode
        h, w = observation_height, observation_width
        self.observation_space = gym.spaces.Dict(
            {
                "agent_pos": self.sim.observation_space["observation.state"],
                "pixels": gym.spaces.Dict(
                    {c: gym.spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8) for c in self.sim.cameras}
                ),
            }
        )
        self.action_space = self.sim.action_space

    @property
    def task_description(self) -> str:
        """The configuration's own task string (LAV-ACT and language policies read it; ConceptACT does not)."""
        return self.sim.config.description if self.sim.config is not None else ""

    @property
    def task(self) -> str:
        return self.task_description

    def configuration_for(self, seed: int) -> str:
        return self.configurations[seed % len(self.configurations)].id

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        if "config" not in options and seed is not None:
            options["config"] = self.configuration_for(seed)
        obs, info = self.sim.reset(seed=seed, options=options)  # no seed: drawn from the env's generator
        return self._observation(obs), info

    def step(self, action):
        obs, _, terminated, truncated, info = self.sim.step(action)
        reward = float(info["score"]) if terminated or truncated else 0.0
        return self._observation(obs), reward, terminated, truncated, info

    def _observation(self, obs: dict) -> dict:
        return {
            "agent_pos": obs["observation.state"],
            "pixels": {c: obs[f"observation.images.{c}"] for c in self.sim.cameras},
        }

    def render(self) -> np.ndarray:
        return self.sim.render()

    def close(self) -> None:
        self.sim.close()


@EnvConfig.register_subclass("conceptact")
@dataclass
class ConceptActEnvConfig(EnvConfig):
    """``--env.type=conceptact``: ``--env.task`` sorting|ordering, ``--env.rule``, ``--env.split``, image size."""

    task: str | None = "sorting"
    rule: str | None = None  # sorting: prose (default) or formula; match the rule the policy was trained under
    split: str = "eval"  # held-out configurations; "train" or "all" for the others
    fps: int = CONTROL_HZ
    observation_height: int = 96
    observation_width: int = 128
    episode_length: int | None = None  # None: the task's limit (sorting 300 steps, ordering 750)
    render_mode: str = "rgb_array"
    render_height: int = 480  # lerobot-eval's videos: the front view with shadows (policies never see it)
    render_width: int = 640
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if self.task not in TASKS:
            raise ValueError(f"--env.task={self.task!r}: expected one of {list(TASKS)}")
        shape = (self.observation_height, self.observation_width, 3)
        self.features = {
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(6,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(6,)),
            **{f"pixels/{c}": PolicyFeature(type=FeatureType.VISUAL, shape=shape) for c in CAMERAS},
        }
        self.features_map = {
            "action": "action",
            "agent_pos": "observation.state",
            **{f"pixels/{c}": f"observation.images.{c}" for c in CAMERAS},
        }

    @property
    def package_name(self) -> str:
        return GYM_NAMESPACE

    @property
    def gym_kwargs(self) -> dict:
        return {
            "rule": self.rule,
            "split": self.split,
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "episode_length": self.episode_length,
            "render_mode": self.render_mode,
            "render_height": self.render_height,
            "render_width": self.render_width,
        }


def _register_gym_ids() -> None:
    for task in TASKS:
        env_id = f"{GYM_NAMESPACE}/{task}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"{__name__}:LeRobotTaskEnv", kwargs={"task": task})


_register_gym_ids()
