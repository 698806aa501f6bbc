"""Recording scripted demonstrations as a LeRobot v3.0 dataset with concepts (the library behind
``conceptact collect``, ``make demo`` and the tests).

Each episode stores, per 30 Hz step, the observation (joint state and every camera image) and the joint
targets the demonstrator sent in it, the configuration's specific description as the task string, and the
configuration's concepts in ``meta/concepts.json``. An episode that misses full score (rare, see
``benchmarks/bench_sim.py success``) is discarded and retried with a fresh seed, so datasets hold only
successful demonstrations; the summary says how many were retried.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from conceptact.constants import ACTION, OBS_STATE, image_key

MAX_ATTEMPTS = 5  # per episode, before giving up on a configuration


@dataclass
class CollectSummary:
    path: Path
    episodes: int
    configurations: int
    frames: int
    retries: int

    def __str__(self) -> str:
        per = self.episodes // max(1, self.configurations)
        return (
            f"wrote {self.path}: {self.episodes} episodes ({self.configurations} configurations × {per}), "
            f"{self.frames} frames; {self.retries} failed demonstrations retried"
        )


class DemonstratorFailed(RuntimeError):
    """The scripted demonstrator missed full score ``MAX_ATTEMPTS`` times in a row on one configuration."""


def features(env) -> dict:
    """LeRobot ``info.json`` features for the env's state, action and cameras."""
    from conceptact.sim.env import STATE_NAMES

    out = {
        OBS_STATE: {"dtype": "float32", "shape": [6], "names": STATE_NAMES},
        ACTION: {"dtype": "float32", "shape": [6], "names": STATE_NAMES},
    }
    h, w = env.image_size
    for cam in env.cameras:
        out[image_key(cam)] = {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"]}
    return out


def select_configurations(task, split: str | None, configs: Sequence[str] | None = None) -> list:
    """The split's configurations (``None`` or ``"all"``: every one), restricted to ``configs`` when given."""
    chosen = task.configurations_for(None if split in (None, "all") else split)
    if configs:
        wanted = [task.configuration(c) for c in configs]  # KeyError names unknown ids
        chosen = [c for c in chosen if c in wanted]
        if not chosen:
            raise ValueError(f"none of the configurations {list(configs)} is in split {split!r}")
    return chosen


def record_episode(env, demo, writer, config, seed: int) -> tuple[bool, int]:
    """Run one demonstration into ``writer``'s buffer; save it if it reached full score, else drop it."""
    from conceptact.sim.demonstrator import run_episode

    def add(obs, action):
        writer.add_frame({**obs, ACTION: action})

    info = run_episode(env, demo, seed=seed, config=config.id, on_step=add)
    if not info["is_success"]:
        writer.clear_episode_buffer()
        return False, info["steps"]
    writer.save_episode(task=config.description, concepts=dict(config.concepts))
    return True, info["steps"]


def collect_demonstrations(
    task: str,
    out: str | Path,
    split: str | None = "train",
    episodes_per_config: int = 1,
    configs: Sequence[str] | None = None,
    seed: int = 0,
    rule: str | None = None,
    image_size: tuple[int, int] = (96, 128),
    video_codec: str = "av1",
    overwrite: bool = False,
    progress: bool = True,
) -> CollectSummary:
    """Record ``episodes_per_config`` demonstrations of every selected configuration into a new dataset."""
    from tqdm import tqdm

    from conceptact.data import LeRobotDatasetWriter
    from conceptact.sim.demonstrator import ScriptedDemonstrator
    from conceptact.sim.env import make_env

    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: already exists; pass --overwrite to replace it")
    if episodes_per_config < 1:
        raise ValueError(f"--episodes-per-config must be >= 1, got {episodes_per_config}")
    env = make_env(task, rule=rule, image_size=tuple(image_size), terminate_on_success=False)
    try:
        chosen = select_configurations(env.task, split, configs)
        writer = LeRobotDatasetWriter.create(
            out,
            fps=env.metadata["render_fps"],
            features=features(env),
            robot_type="so100",
            concept_schema=env.task.concept_schema,
            concept_source={"task": env.task.name, "rule": env.task.rule},  # the targets depend on the rule
            video_codec=video_codec,
            overwrite=overwrite,
        )
        jobs = [c for c in chosen for _ in range(episodes_per_config)]
        demo = ScriptedDemonstrator(env)
        retries, frames, attempt = 0, 0, 0
        with writer:  # finalizes on success; on any error (or Ctrl-C) discards the partial dataset
            for config in tqdm(jobs, desc=f"collect {task}/{split}", unit="ep", disable=not progress):
                for _ in range(MAX_ATTEMPTS):
                    demo.rng = np.random.default_rng([seed, attempt])  # one stream per attempt
                    ok, steps = record_episode(env, demo, writer, config, seed=seed * 1_000_003 + attempt)
                    attempt += 1
                    if ok:
                        frames += steps
                        break
                    retries += 1
                else:
                    raise DemonstratorFailed(f"configuration {config.id}: the demonstrator failed {MAX_ATTEMPTS} times")
    finally:
        env.close()
    return CollectSummary(out, len(jobs), len(chosen), frames, retries)
