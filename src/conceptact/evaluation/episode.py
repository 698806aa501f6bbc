"""Episodes in flight: one ``EpisodeRun`` per rollout, stepped alone or several in lockstep.

``run_lockstep`` steps every run of a wave with one batched policy call per control step (row r of the
batch is run r); a run that terminates (full score) or truncates (max steps) leaves the batch, and the
policy keeps the other rows' chunk history (``select_rows``). A wave of one is exactly the single-episode
rollout. A wider wave computes the same policy on stacked observations: the numbers agree with the
one-at-a-time rollout to float32 rounding (batched convolutions sum in another order), so episodes match it
in distribution, not bit for bit; that is why ``EvalConfig.batch`` defaults to 1.
"""

from __future__ import annotations

import math

import numpy as np

from conceptact.constants import TASK
from conceptact.evaluation.results import CURVE_BINS, ConceptPrediction, EpisodeResult
from conceptact.sim.tasks import Configuration
from conceptact.threads import poll_cores


class EpisodeRun:
    """One rollout's state: the env it runs in, its observation, and what is measured along the way."""

    def __init__(self, policy, env, config: Configuration, seed: int, episode: int = 0, video=None):
        self.policy, self.env, self.config, self.video = policy, env, config, video
        self.seed, self.episode = seed, episode
        self.obs, self.info = env.reset(seed=seed, options={"config": config.id})
        self.truth = dict(self.info["concepts"])
        self.steps, self.done = 0, False
        self.closing = ClosingMonitor(env)
        self.beliefs = ConceptTracker(policy, self.truth)

    def observation(self) -> dict:
        # The configuration's own description rides along as LeRobot's `task` field: LAV-ACT reads it (or
        # replaces it by its generic one); every other method ignores it.
        return {**self.obs, TASK: self.config.description}

    def step(self, action: np.ndarray, row: int) -> None:
        """Record what the policy believes now (its batch row ``row``), then act."""
        self.beliefs.update(row)
        if self.video is not None:
            self.video.add(self.obs, self.steps, self.info["score"], self.info["max_score"], self._overlay(row))
        self.closing.update(action)
        self.obs, _, terminated, truncated, self.info = self.env.step(action)
        self.steps += 1
        self.done = terminated or truncated

    def finish(self, row: int) -> EpisodeResult:
        """The final state too goes into the video (frames = steps + 1); the last query's concepts are row's."""
        video_path = None
        if self.video is not None:
            self.video.add(self.obs, self.steps, self.info["score"], self.info["max_score"], self._overlay(row))
            video_path = str(self.video.close())
            self.video = None
        objects = self.env.scene.object_states()
        return EpisodeResult(
            episode=self.episode,
            config_id=self.config.id,
            seed=self.seed,
            score=int(self.info["score"]),
            max_score=int(self.info["max_score"]),
            steps=self.steps,
            success=bool(self.info["is_success"]),
            grasped=any(o.grasped for o in objects),
            concepts=concept_predictions(self.policy, self.truth, row),
            video=video_path,
            closing_error_mm=self.closing.error_mm,
            closing_height_mm=self.closing.height_mm,
            closing_yaw_error_deg=self.closing.yaw_error_deg,
            first_concepts=self.beliefs.first,
            concept_curve=self.beliefs.curve(),
            object_type=self.env.task.object_type(self.config),
            held_out=self.config.split == "eval",
            outcome=self.env.task.outcome(self.config, objects),
        )

    def abort(self) -> None:
        if self.video is not None:
            self.video.abort()
            self.video = None

    def _overlay(self, row: int) -> dict[str, tuple[str, float, str | None]]:
        preds = concept_predictions(self.policy, self.truth, row)
        return {name: (p.value, p.confidence, p.true) for name, p in preds.items()}


def run_lockstep(policy, runs: list[EpisodeRun]) -> list[EpisodeResult]:
    """Step ``runs`` together until each ends; results in the order the runs finish."""
    policy.reset()
    active, results = list(runs), []
    try:
        while active:
            observations = [r.observation() for r in active]
            batch = {k: np.stack([o[k] for o in observations]) for k in observations[0] if k != TASK}
            batch[TASK] = [o[TASK] for o in observations]
            actions = policy.select_action(batch).detach().cpu().numpy()  # (B, A)
            for row, run in enumerate(active):
                run.step(actions[row], row)
            poll_cores()  # other work came to share the cores: stop spinning threads on theirs
            if any(r.done for r in active):
                results += [r.finish(row) for row, r in enumerate(active) if r.done]
                keep = [row for row, r in enumerate(active) if not r.done]
                if keep:
                    policy.select_rows(keep)
                active = [active[row] for row in keep]
    except BaseException:
        for run in active:
            run.abort()
        raise
    return results


class ConceptTracker:
    """The policy's concept beliefs through an episode: the first query's in full, and per step whether the
    current belief (the latest query's argmax) was right, binned into tenths of the episode.
    """

    def __init__(self, policy, truth: dict[str, str]):
        self.policy, self.truth = policy, truth
        self.first: dict[str, ConceptPrediction] = {}
        self.right: dict[str, list[bool]] = {}  # class → one flag per step

    def update(self, row: int = 0) -> None:
        beliefs = concept_predictions(self.policy, self.truth, row)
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
        # Angle between the fingers' closing direction and the nearest way to grip that object (a cube
        # across either face pair, a rectangle only across its short side, a cylinder any way): 90° is a
        # rectangle taken by its long side, wider than the open gripper.
        self.yaw_error_deg: float | None = None
        self._was_open = False

    def update(self, action: np.ndarray) -> None:
        if self.error_mm is not None:
            return
        gripper = float(action[5])
        if gripper >= self.threshold:
            self._was_open = True
        elif self._was_open:
            from conceptact.sim.layout import grasp_symmetry

            scene = self.scene
            site = scene.data.site_xpos[scene.grasp_site]
            poses = [scene.object_pose(i) for i in range(len(scene.active))]
            k = min(range(len(poses)), key=lambda i: float(np.linalg.norm(site[:2] - poses[i][0][:2])))
            (centre, yaw), shape = poses[k], scene.active[k][0]
            self.error_mm = 1000.0 * float(np.linalg.norm(site[:2] - centre[:2]))
            self.height_mm = 1000.0 * float(site[2] - centre[2])
            rot = scene.data.site_xmat[scene.grasp_site].reshape(3, 3)
            closing = math.atan2(rot[1, 1], rot[0, 1])  # the site's y axis: the fingers' closing direction
            period = grasp_symmetry(shape)
            off = (closing - (yaw + math.pi / 2)) % period if period else 0.0  # the object grips along its y
            self.yaw_error_deg = math.degrees(min(off, period - off)) if period else 0.0


def concept_predictions(policy, truth: dict[str, str] | None = None, row: int = 0) -> dict[str, ConceptPrediction]:
    """The policy's last query's concept probabilities for batch row ``row``, with argmax value names."""
    schema = getattr(policy.config, "schema", None)
    last = getattr(policy, "last_concepts", None) or {}
    if schema is None or not last:
        return {}
    out = {}
    for cls in schema.classes:
        if cls.name not in last:
            continue
        probs = last[cls.name].detach().float().cpu()[row].reshape(-1)  # (C,) from (B, C)
        k = int(probs.argmax())
        true = (truth or {}).get(cls.name)
        out[cls.name] = ConceptPrediction(
            probs=[float(p) for p in probs],
            value=cls.values[k],
            confidence=float(probs[k]),
            true=true if true in cls.values else None,
        )
    return out
