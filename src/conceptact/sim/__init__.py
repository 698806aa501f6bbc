"""Simulated SO-100-style benchmark (SPEC §3): the paper's sorting and ordering tasks in MuJoCo.

Public API::

    task = get_task("sorting", rule="prose")         # rules, configurations, splits, scoring
    env = make_env("sorting", image_size=(96, 128))   # gymnasium env; also gym.make("conceptact/Sorting-v0")
    demo = ScriptedDemonstrator(env, rng=np.random.default_rng(0))

``MUJOCO_GL`` must be chosen before ``mujoco`` is first imported, so it is set here (EGL renders offscreen on
headless CPU machines); a user's own setting wins. The env and demonstrator load lazily, so task queries
(``conceptact tasks show``) never import MuJoCo.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from conceptact.lazy import lazy_names  # noqa: E402
from conceptact.sim.tasks import Configuration, Task, get_task, task_names  # noqa: E402

_LAZY = {
    "make_env": "conceptact.sim.env",
    "ConceptActEnv": "conceptact.sim.env",
    "register_envs": "conceptact.sim.env",
    "ScriptedDemonstrator": "conceptact.sim.demonstrator",
    "run_episode": "conceptact.sim.demonstrator",
}

__getattr__ = lazy_names(__name__, _LAZY)


ENV_IDS = {"sorting": "conceptact/Sorting-v0", "ordering": "conceptact/Ordering-v0"}


def _register() -> None:
    """Make ``gym.make("conceptact/Sorting-v0")`` / ``"conceptact/Ordering-v0"`` work after ``import
    conceptact.sim`` (entry points are strings, so this imports neither MuJoCo nor the env module).
    """
    import gymnasium

    for task, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="conceptact.sim.env:ConceptActEnv", kwargs={"task": task})


_register()

__all__ = ["ENV_IDS", "Configuration", "Task", "get_task", "task_names", *_LAZY]
