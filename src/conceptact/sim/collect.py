"""Recording scripted demonstrations as a LeRobot v3.0 dataset with concepts (the library behind
``conceptact collect``, ``make demo`` and the tests).

Each episode stores, per 30 Hz step, the observation (joint state and every camera image) and the joint
targets the demonstrator sent in it, the configuration's specific description as the task string, and the
configuration's concepts in ``meta/concepts.json``. An episode that misses full score (rare, see
``benchmarks/bench_sim.py success``) is discarded and retried with a fresh seed, so datasets hold only
successful demonstrations; the summary says how many were retried.

``noise`` (``conceptact collect --noise DEG``) perturbs the executed arm targets (``sim.demonstrator.ActionNoise``)
while the recorded action stays the demonstrator's, so the data shows corrections back to the path. Its own
generator is seeded beside the demonstrator's, so noise 0 leaves every byte as it was; the dataset's
``meta/concepts.json`` ``source`` records the scale.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from conceptact.choices import check_noise
from conceptact.constants import ACTION, OBS_STATE, image_key

MAX_ATTEMPTS = 5  # per episode, before giving up on a configuration
NOISE_STREAM = 1  # appended to an attempt's demonstrator seed: the noise generator's own stream
NOISE_TAU_STEPS = 10.0  # the noise's time constant (1/3 s at 30 Hz): long enough for the arm to follow it


def noise_source(noise_deg: float) -> dict[str, str]:
    """What ``meta/concepts.json`` records of the demonstrator noise ({} without it: the meta stays as before)."""
    if not noise_deg:
        return {}
    return {
        "demonstrator_noise_deg": f"{noise_deg:g}",
        "demonstrator_noise": (
            f"executed arm-joint targets perturbed by Ornstein-Uhlenbeck noise (std {noise_deg:g} deg, "
            f"tau {NOISE_TAU_STEPS:g} steps); the recorded actions are the demonstrator's unperturbed targets"
        ),
    }


@dataclass
class CollectSummary:
    path: Path
    episodes: int
    configurations: int
    frames: int
    retries: int
    noise_deg: float = 0.0

    @property
    def success_rate(self) -> float:
        """The demonstrator's share of attempts that reached full score (every episode kept is one)."""
        return self.episodes / max(1, self.episodes + self.retries)

    def __str__(self) -> str:
        per = self.episodes // max(1, self.configurations)
        noise = f", executed targets perturbed by {self.noise_deg:g}° noise" if self.noise_deg else ""
        return (
            f"wrote {self.path}: {self.episodes} episodes ({self.configurations} configurations × {per}), "
            f"{self.frames} frames; {self.retries} failed demonstrations retried "
            f"(demonstrator success {self.success_rate:.0%}{noise})"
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
            from conceptact.evaluation.rollout import other_split_hint

            raise ValueError(
                f"none of the configurations {list(configs)} is in split {split!r}{other_split_hint(task, configs)}"
            )
    return chosen


def attempt_seeds(seed: int, job: int, jobs: int, attempt: int) -> tuple[list[int], int]:
    """(demonstrator rng seed, env reset seed) of ``attempt`` (0: the first) at job ``job`` of ``jobs``.

    A job's first attempt is stream ``job``; its retries take streams past every first attempt. The streams
    depend only on the job, never on which worker ran it or on other jobs' retries, so the demonstrations are
    the same collected by one process or several.
    """
    stream = job if attempt == 0 else jobs + job * MAX_ATTEMPTS + attempt
    return [seed, stream], seed * 1_000_003 + stream


def record_job(
    env, demo, config, seed: int, job: int, jobs: int, noise_deg: float = 0.0
) -> tuple[dict[str, np.ndarray], int]:
    """One successful demonstration of ``config`` (retrying up to ``MAX_ATTEMPTS``): its frames as arrays
    stacked per feature (the observation with the demonstrator's action in it) and the number of failed
    attempts. ``noise_deg`` > 0 perturbs what the arm executes, not what is recorded.
    """
    from conceptact.sim.demonstrator import ActionNoise, run_episode

    for attempt in range(MAX_ATTEMPTS):
        rng_seed, reset_seed = attempt_seeds(seed, job, jobs, attempt)
        demo.rng = np.random.default_rng(rng_seed)
        noise = None
        if noise_deg:
            noise = ActionNoise(noise_deg, np.random.default_rng([*rng_seed, NOISE_STREAM]), NOISE_TAU_STEPS)
        frames: list[dict] = []
        info = run_episode(env, demo, seed=reset_seed, config=config.id, on_step=_append_to(frames), noise=noise)
        if info["is_success"]:
            return {k: np.stack([f[k] for f in frames]) for k in frames[0]}, attempt
    raise DemonstratorFailed(f"configuration {config.id}: the demonstrator failed {MAX_ATTEMPTS} times")


def _append_to(frames: list[dict]):
    return lambda obs, action: frames.append({**obs, ACTION: action})


_WORKER: dict = {}  # per collection worker process: its env and demonstrator, built on its first job


def _record_in_worker(job: tuple) -> tuple[dict[str, np.ndarray], int]:
    from conceptact.sim.demonstrator import ScriptedDemonstrator
    from conceptact.sim.env import make_env

    task, rule, image_size, config_id, seed, index, jobs, noise_deg = job
    key = (task, rule, image_size)
    if _WORKER.get("key") != key:
        if "env" in _WORKER:
            _WORKER["env"].close()
        env = make_env(task, rule=rule, image_size=image_size, terminate_on_success=False)
        _WORKER.update(key=key, env=env, demo=ScriptedDemonstrator(env))
    env = _WORKER["env"]
    return record_job(env, _WORKER["demo"], env.task.configuration(config_id), seed, index, jobs, noise_deg)


def collection_workers(episodes: int, requested: int | None = None) -> int:
    """Processes to collect ``episodes`` with: ``requested``, else one per core once there are ≥ 4 episodes
    per process (a worker's start, ≈ 3 s, is then well paid for: an ordering demonstration takes ≈ 4.5 s).
    """
    from conceptact.workers import worker_count

    if requested is not None:
        return worker_count(episodes, requested)
    return worker_count(max(1, episodes // 4))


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
    workers: int | None = None,
    noise: float = 0.0,
) -> CollectSummary:
    """Record ``episodes_per_config`` demonstrations of every selected configuration into a new dataset.

    ``workers`` processes run the demonstrator (None: :func:`collection_workers`); this one encodes and writes
    the episodes in order, so the demonstrations (states, actions, concepts) do not depend on the number of
    workers; the videos agree but for rendering and encoding rounding at a few edge pixels.
    """
    from tqdm import tqdm

    from conceptact.data import LeRobotDatasetWriter
    from conceptact.sim.demonstrator import ScriptedDemonstrator
    from conceptact.sim.env import make_env
    from conceptact.workers import imap_in_processes

    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: already exists; pass --overwrite to replace it")
    if episodes_per_config < 1:
        raise ValueError(f"--episodes-per-config must be >= 1, got {episodes_per_config}")
    noise = check_noise("--noise ", noise)
    env = make_env(task, rule=rule, image_size=tuple(image_size), terminate_on_success=False)
    try:
        chosen = select_configurations(env.task, split, configs)
        writer = LeRobotDatasetWriter.create(
            out,
            fps=env.metadata["render_fps"],
            features=features(env),
            robot_type="so100",
            concept_schema=env.task.concept_schema,
            # the targets depend on the rule; noisy data says so
            concept_source={"task": env.task.name, "rule": env.task.rule, **noise_source(noise)},
            video_codec=video_codec,
            overwrite=overwrite,
        )
        jobs = [c for c in chosen for _ in range(episodes_per_config)]
        n = collection_workers(len(jobs), workers)
        if n > 1:
            env.close()  # the workers build their own
            args = [
                (task, env.task.rule, tuple(image_size), c.id, seed, j, len(jobs), noise) for j, c in enumerate(jobs)
            ]
            episodes = imap_in_processes(_record_in_worker, args, n)
        else:
            demo = ScriptedDemonstrator(env)
            episodes = (record_job(env, demo, c, seed, j, len(jobs), noise) for j, c in enumerate(jobs))
        retries, frames = 0, 0
        # The writer finalizes on success and on any error (Ctrl-C, SIGTERM) discards the partial dataset;
        # closing the episodes stops the workers at once, not whenever the generator is collected.
        with writer, contextlib.closing(episodes):
            bar = tqdm(
                zip(jobs, episodes), total=len(jobs), desc=f"collect {task}/{split}", unit="ep", disable=not progress
            )
            for config, (columns, failed) in bar:
                length = len(columns[ACTION])
                for t in range(length):
                    writer.add_frame({k: v[t] for k, v in columns.items()})
                writer.save_episode(task=config.description, concepts=dict(config.concepts))
                frames += length
                retries += failed
    finally:
        env.close()
    return CollectSummary(out, len(jobs), len(chosen), frames, retries, noise)
