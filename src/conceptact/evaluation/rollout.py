"""Closed-loop rollouts of a policy in the simulated benchmark (paper §4; SPEC §3).

``evaluate_policy`` serves three callers with one code path: ``conceptact eval`` (a loaded checkpoint),
the trainer's periodic evaluation (the in-memory policy being trained; its train/eval mode and execution
settings are restored afterwards) and ``make demo``. Episodes cycle round-robin through the split's
configurations and episode ``i`` resets the env with seed ``seed + i``, so two evaluations with the same
arguments see identical initial states. The policy only ever receives observations: the configuration's
concepts are read from the env's ``info`` afterwards, to score the policy's concept predictions.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from conceptact.constants import OBS_STATE, TASK
from conceptact.evaluation.config import EvalConfig
from conceptact.evaluation.results import CURVE_BINS, ConceptPrediction, EpisodeResult, EvalResult
from conceptact.sim.tasks import Configuration, Task, get_task


def evaluate_policy(policy, config: EvalConfig, progress: bool = True) -> EvalResult:
    """Roll ``policy`` out and score it as ``config`` says; see the module docstring and ``EvalConfig``.

    ``config.task`` must be set here (callers with a dataset infer it first, ``infer_task``).
    """
    if config.task is None:
        raise ValueError("EvalConfig.task is unset: name the task to evaluate in (sorting or ordering)")
    task = get_task(config.task, config.rule)
    split = None if config.split == "all" else config.split
    chosen = _configurations(task, split, config.configs)
    n = len(chosen) if config.episodes is None else config.episodes
    seed = config.seed or 0
    image_size = tuple(config.image_size or policy.config.image_size)
    env = _make_env(policy, task, image_size, config.max_steps)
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
    }
    start = time.perf_counter()
    results: list[EpisodeResult] = []
    try:
        with _execution(policy, config.n_action_steps, config.temporal_ensemble):
            settings.update(_execution_settings(policy))
            bar = _progress(n, progress, f"eval {task.name}")
            for i in range(n):
                configuration = chosen[i % len(chosen)]
                record = config.video_episodes is None or i < config.video_episodes
                video = _video(video_dir if record else None, i, configuration, env, policy, image_size)
                results.append(run_episode(policy, env, configuration, seed + i, episode=i, video=video))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(score=f"{np.mean([r.score for r in results]):.2f}")
            if bar is not None:
                bar.close()
    finally:
        env.close()
    return EvalResult(
        task=task.name,
        split=config.split,
        settings=settings,
        episodes=results,
        wall_time_s=time.perf_counter() - start,
    )


def run_episode(policy, env, config: Configuration, seed: int, episode: int = 0, video=None) -> EpisodeResult:
    """One rollout until the env terminates (full score) or truncates (max steps)."""
    obs, info = env.reset(seed=seed, options={"config": config.id})
    policy.reset()
    truth = dict(info["concepts"])
    steps, done, video_path, closing = 0, False, None, ClosingMonitor(env)
    beliefs = ConceptTracker(policy, truth)
    try:
        while not done:
            # The configuration's own description rides along as LeRobot's `task` field: LAV-ACT reads it
            # (or replaces it by its generic one); every other method ignores it.
            action = policy.select_action({**obs, TASK: config.description})  # (A,)
            beliefs.update()
            if video is not None:
                video.add(obs, steps, info["score"], info["max_score"], _overlay(policy, truth))
            action = action.detach().cpu().numpy()
            closing.update(action)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
        if video is not None:  # the final state too: frames = steps + 1
            video.add(obs, steps, info["score"], info["max_score"], _overlay(policy, truth))
            video_path = str(video.close())
    except BaseException:
        if video is not None:
            video.abort()
        raise
    objects = env.scene.object_states()
    return EpisodeResult(
        episode=episode,
        config_id=config.id,
        seed=seed,
        score=int(info["score"]),
        max_score=int(info["max_score"]),
        steps=steps,
        success=bool(info["is_success"]),
        grasped=any(o.grasped for o in objects),
        concepts=concept_predictions(policy, truth),
        video=video_path,
        closing_error_mm=closing.error_mm,
        closing_height_mm=closing.height_mm,
        first_concepts=beliefs.first,
        concept_curve=beliefs.curve(),
        object_type=env.task.object_type(config),
        held_out=config.split == "eval",
        outcome=env.task.outcome(config, objects),
    )


class ConceptTracker:
    """The policy's concept beliefs through an episode: the first query's in full, and per step whether the
    current belief (the latest query's argmax) was right, binned into tenths of the episode.
    """

    def __init__(self, policy, truth: dict[str, str]):
        self.policy, self.truth = policy, truth
        self.first: dict[str, ConceptPrediction] = {}
        self.right: dict[str, list[bool]] = {}  # class → one flag per step

    def update(self) -> None:
        beliefs = concept_predictions(self.policy, self.truth)
        if not self.first:
            self.first = beliefs
        for name, pred in beliefs.items():
            if pred.correct is not None:
                self.right.setdefault(name, []).append(pred.correct)

    def curve(self) -> dict[str, list[float | None]]:
        out = {}
        for name, flags in self.right.items():
            bins: list[list[bool]] = [[] for _ in range(CURVE_BINS)]
            for t, ok in enumerate(flags):
                bins[t * CURVE_BINS // len(flags)].append(ok)
            out[name] = [sum(b) / len(b) if b else None for b in bins]
        return out


class ClosingMonitor:
    """Records where the hand is when the gripper is first commanded to close (``closing_error_mm``)."""

    def __init__(self, env):
        from conceptact.sim.demonstrator import OPEN

        self.scene = env.scene
        self.threshold = 0.5 * OPEN  # half of the demonstrations' opening (the start pose is below it)
        self.error_mm: float | None = None
        self.height_mm: float | None = None  # grasp site above that object's centre
        self._was_open = False

    def update(self, action: np.ndarray) -> None:
        if self.error_mm is not None:
            return
        gripper = float(action[5])
        if gripper >= self.threshold:
            self._was_open = True
        elif self._was_open:
            site = self.scene.data.site_xpos[self.scene.grasp_site]
            centres = [self.scene.object_pose(i)[0] for i in range(len(self.scene.active))]
            nearest = min(centres, key=lambda c: float(np.linalg.norm(site[:2] - c[:2])))
            self.error_mm = 1000.0 * float(np.linalg.norm(site[:2] - nearest[:2]))
            self.height_mm = 1000.0 * float(site[2] - nearest[2])


def concept_predictions(policy, truth: dict[str, str] | None = None) -> dict[str, ConceptPrediction]:
    """The policy's last query's concept probabilities as plain lists with argmax value names."""
    schema = getattr(policy.config, "schema", None)
    last = getattr(policy, "last_concepts", None) or {}
    if schema is None or not last:
        return {}
    out = {}
    for cls in schema.classes:
        if cls.name not in last:
            continue
        probs = last[cls.name].detach().float().cpu().reshape(-1)  # (C,) from (1, C)
        k = int(probs.argmax())
        true = (truth or {}).get(cls.name)
        out[cls.name] = ConceptPrediction(
            probs=[float(p) for p in probs],
            value=cls.values[k],
            confidence=float(probs[k]),
            true=true if true in cls.values else None,
        )
    return out


# --- setup ---------------------------------------------------------------------------------------------
def _configurations(task: Task, split: str | None, configs: Sequence[str] | None) -> list[Configuration]:
    chosen = task.configurations_for(split)
    if configs:
        wanted = {task.configuration(c).id for c in configs}  # KeyError names an unknown id
        chosen = [c for c in chosen if c.id in wanted]
    if not chosen:
        raise ValueError(
            f"task {task.name!r}: no configurations in split {split!r}" + (f" among {list(configs)}" if configs else "")
        )
    return chosen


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


def _overlay(policy, truth: dict[str, str]) -> dict[str, tuple[str, float, str | None]]:
    return {name: (p.value, p.confidence, p.true) for name, p in concept_predictions(policy, truth).items()}


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="ep", leave=False)
