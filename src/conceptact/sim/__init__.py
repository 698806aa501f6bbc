"""Simulated SO-100-style benchmark (SPEC §3): the paper's sorting and ordering tasks in MuJoCo.

``MUJOCO_GL`` must be chosen before ``mujoco`` is first imported, so it is set here (EGL renders offscreen on
headless CPU machines); a user's own setting wins.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from conceptact.sim.tasks import Configuration, Task, get_task, task_names  # noqa: E402

__all__ = ["Configuration", "Task", "get_task", "task_names"]
