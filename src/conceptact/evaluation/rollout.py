"""Closed-loop rollouts of a policy in the simulated benchmark (paper §4; SPEC §3).

``evaluate_policy`` serves three callers with one code path: ``conceptact eval`` (a loaded checkpoint),
the trainer's periodic evaluation (the in-memory policy being trained; its train/eval mode and execution
settings are restored afterwards) and ``make demo``. Episodes cycle round-robin through the split's
configurations and episode ``i`` resets the env with seed ``seed + i``, so two evaluations with the same
arguments see identical initial states; ``EvalConfig.batch`` of them run at a time in lockstep
(``evaluation/episode.py``). The policy only ever receives observations: the configuration's concepts are
read from the env's ``info`` afterwards, to score the policy's concept predictions.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from conceptact.constants import OBS_STATE
from conceptact.evaluation.config import EvalConfig
from conceptact.evaluation.episode import EpisodeRun, run_lockstep
from conceptact.evaluation.interventions import followed
from conceptact.evaluation.results import EpisodeResult, EvalResult
from conceptact.sim.tasks import Configuration, Task, get_task


def evaluate_policy(policy, config: EvalConfig, progress: bool = True) -> EvalResult:
    """Roll ``policy`` out and score it as ``config`` says; see the module docstring and ``EvalConfig``.

    ``config.task`` must be set here (callers with a dataset infer it first, ``infer_task``).
    """
    if config.task is None:
        raise ValueError("EvalConfig.task is unset: name the task to evaluate in (sorting or ordering)")
    check_can_intervene(policy, config.interventions)
    task = get_task(config.task, config.rule)
    split = None if config.split == "all" else config.split
    chosen = _configurations(task, split, config.configs)
    n = len(chosen) if config.episodes is None else config.episodes
    seed = config.seed or 0
    image_size = tuple(config.image_size or policy.config.image_size)
    envs = []
    try:
        for _ in range(min(config.batch, n)):
            envs.append(_make_env(policy, task, image_size, config.max_steps))
    except BaseException:
        for env_ in envs:
            env_.close()
        raise
    env = envs[0]
    video_dir = config.video_dir
    settings = {
        "task": task.name,
        "rule": task.rule,
        "split": config.split,
        "episodes": n,
        "seed": seed,
        "max_steps": env.max_episode_steps,
        "image_size": list(image_size),
        "configs": [c.id for c in chosen],
        "video_dir": video_dir,
        "batch": len(envs),
        **({"interventions": dict(config.interventions)} if config.interventions else {}),
    }
    start = time.perf_counter()
    results: list[EpisodeResult] = []
    try:
        with _execution(policy, config.n_action_steps, config.temporal_ensemble), _intervened(policy, config):
            settings.update(_execution_settings(policy))
            bar = _progress(n, progress, f"eval {task.name}")
            for first in range(0, n, len(envs)):  # waves of up to `batch` episodes stepped in lockstep
                runs = []
                for env_, i in zip(envs, range(first, min(n, first + len(envs)))):
                    configuration = chosen[i % len(chosen)]
                    record = config.video_episodes is None or i < config.video_episodes
                    video = _video(video_dir if record else None, i, configuration, env_, policy, image_size)
                    runs.append(EpisodeRun(policy, env_, configuration, seed + i, episode=i, video=video))
                for result in run_lockstep(policy, runs):
                    results.append(result)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(score=f"{np.mean([r.score for r in results]):.2f}")
            results.sort(key=lambda r: r.episode)
            if config.interventions:
                by_id = {c.id: c for c in chosen}
                for r in results:
                    r.followed = followed(task.name, task.rule, by_id[r.config_id], r.outcome, config.interventions)
            if bar is not None:
                bar.close()
    finally:
        for env_ in envs:
            env_.close()
    return EvalResult(
        task=task.name,
        split=config.split,
        settings=settings,
        episodes=results,
        wall_time_s=time.perf_counter() - start,
    )


def run_episode(policy, env, config: Configuration, seed: int, episode: int = 0, video=None) -> EpisodeResult:
    """One rollout until the env terminates (full score) or truncates (max steps)."""
    (result,) = run_lockstep(policy, [EpisodeRun(policy, env, config, seed, episode, video)])
    return result


# --- setup ---------------------------------------------------------------------------------------------
def _configurations(task: Task, split: str | None, configs: Sequence[str] | None) -> list[Configuration]:
    chosen = task.configurations_for(split)
    if configs:
        wanted = {task.configuration(c).id for c in configs}  # KeyError names an unknown id
        chosen = [c for c in chosen if c.id in wanted]
    if not chosen:
        raise ValueError(
            f"task {task.name!r}: no configurations in split {split!r}"
            + (f" among {list(configs)}" if configs else "")
            + other_split_hint(task, configs)
        )
    return chosen


def other_split_hint(task: Task, configs: Sequence[str] | None) -> str:
    """``; cube-red-1 is in split 'eval': pass --split eval (or all)`` when the ids belong to another split."""
    splits = sorted({task.configuration(c).split for c in configs or ()})
    if len(splits) != 1:
        return "; pass --split all" if splits else ""
    verb = "is" if len(configs) == 1 else "are"
    return f"; {', '.join(configs)} {verb} in split {splits[0]!r}: pass --split {splits[0]} (or all)"


def check_compatible(policy, env) -> None:
    """Fail before the first step if the policy's inputs/outputs don't match the env, naming both sides."""
    cfg = policy.config
    state_dim = env.observation_space[OBS_STATE].shape[0]
    action_dim = env.action_space.shape[0]
    if cfg.state_dim != state_dim or cfg.action_dim != action_dim:
        raise ValueError(
            f"policy state/action size {cfg.state_dim}/{cfg.action_dim} does not match the "
            f"{env.task.name!r} env's {state_dim}/{action_dim} (SO-100 joints)"
        )


def _make_env(policy, task: Task, image_size: tuple[int, int], max_steps: int | None):
    from conceptact.sim.env import CAMERAS, make_env

    cameras = tuple(policy.config.cameras)
    missing = [c for c in cameras if c not in CAMERAS]
    if missing:
        raise ValueError(
            f"policy cameras {list(cameras)} do not match the {task.name!r} env's cameras "
            f"{list(CAMERAS)} (missing: {missing})"
        )
    env = make_env(task, image_size=image_size, cameras=cameras, max_episode_steps=max_steps)
    try:
        check_compatible(policy, env)
    except ValueError:
        env.close()
        raise
    return env


@contextmanager
def _execution(policy, n_action_steps: int | None, temporal_ensemble: float | None):
    """Temporarily switch chunk execution (at most one of the two: EvalConfig checks); restore config,
    train/eval mode and a fresh queue afterwards.
    """
    original, was_training = policy.config, policy.training
    changes = {}
    if temporal_ensemble is not None:
        changes = {"n_action_steps": 1, "temporal_ensemble_coeff": float(temporal_ensemble)}
    elif n_action_steps is not None:
        changes = {"n_action_steps": int(n_action_steps), "temporal_ensemble_coeff": None}
    try:
        if changes:
            policy.config = original.replace(**changes)  # __post_init__ validates (e.g. n ≤ chunk_size)
        policy.eval()
        policy.reset()
        yield
    finally:
        policy.config = original
        policy.train(was_training)
        policy.reset()


def check_can_intervene(policy, interventions) -> None:
    """Fail before any rollout when ``interventions`` do not fit the policy (InterventionError names why)."""
    if not interventions:
        return
    from conceptact.policies.common.interventions import InterventionError, check_interventions

    if not hasattr(policy, "intervene"):
        raise InterventionError(f"{type(policy).__name__} takes no concept interventions")
    config = policy.config
    check_interventions(getattr(config, "schema", None), interventions, getattr(policy, "name", "?"))


@contextmanager
def _intervened(policy, config: EvalConfig):
    """The config's interventions for the rollouts, and the policy as it was afterwards."""
    if not config.interventions:
        yield
        return
    policy.intervene(config.interventions)
    try:
        yield
    finally:
        policy.intervene({})


def _execution_settings(policy) -> dict:
    cfg = policy.config
    return {
        "method": getattr(policy, "name", type(policy).__name__),
        "chunk_size": cfg.chunk_size,
        "n_action_steps": cfg.n_action_steps,
        "temporal_ensemble_coeff": cfg.temporal_ensemble_coeff,
        "cameras": list(cfg.cameras),
    }


def _video(video_dir, i: int, config: Configuration, env, policy, image_size):
    if video_dir is None:
        return None
    from conceptact.evaluation.video import EpisodeVideo

    schema = getattr(policy.config, "schema", None)
    return EpisodeVideo(
        Path(video_dir) / f"episode_{i:03d}_{config.id}.mp4",
        fps=env.metadata["render_fps"],
        cameras=policy.config.cameras,
        image_size=image_size,
        concept_names=schema.names if schema is not None else (),
        title=f"{env.task.name} {config.id}",
    )


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="ep", leave=False)
