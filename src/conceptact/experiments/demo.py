"""The main job (``make demo``): collect sorting demonstrations, train ACT and ConceptACT at the ``cpu``
preset, evaluate both on the held-out configurations, and write a report.

Everything lands in one output folder (default ``demo_output/``)::

    dataset/                 LeRobot v3.0 sorting demonstrations with concepts (reused when complete)
    runs/<method>/           training runs (config, metrics.jsonl, TensorBoard, checkpoints)
    report/summary.json      {"methods": {m: {mean_score, success_rate, grasp_rate, episodes, per_object,
                                                  concept_accuracy (at the first query),
                                                  reach (where the policy looks: evaluation/reach.py),
                                                  "train_configs": {the same on training configurations}}},
                              "task", "rule", "wall_time_s", "config"}
    report/training_curves.png, report/concept_curves.png (concept accuracy along the episode),
    report/videos/<method>/…mp4,
    report/eval_<method>.json (held-out), report/eval_<method>_train_configs.json
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from conceptact.atomic import atomic_write_bytes
from conceptact.choices import Rule, TaskName, check_choice
from conceptact.evaluation.config import EvalConfig
from conceptact.evaluation.reach import LOOKS_AWAY_BELOW, reach_markdown
from conceptact.experiments.draw_ranges import ranges_markdown
from conceptact.workers import map_in_processes, worker_count

# Training steps per method, per task (docs/learning.md). Sorting: 5900, chosen over the other levers on five
# training-configuration draws ("Every draw"; ≈ 19–22 min with the methods side by side on an AVX-512 CPU; the
# old recipe's 5000 left one draw's ACT at 25 % grasp). Ordering: three pick-and-places per episode and ≈ 4×
# the frames; 5000 steps (0.8 passes) left ConceptACT at 1.40 / 6 held out, 12 000 (≈ 2 passes, ≈ 43 min)
# brought it to 3.67 held out, 4.78 trained on.
DEMO_STEPS = {"sorting": 5900, "ordering": 12000}
# Demonstrations per training configuration, per task (docs/learning.md). Sorting: 40 configurations × 3 =
# 120, with which ConceptACT's concept layer reads the held-out yellow rectangle's colour and the concepts
# steer it (P13, P13′: 3 and 7 of 10 to B, held-out success 65 / 75 %, against 0 and 5 of 10 and 45 / 60 %
# on 80; ACT unchanged, every yellow rectangle to A). Ordering: 54 × 2 = 108.
DEMO_EPISODES_PER_CONFIG = {"sorting": 3, "ordering": 2}


@dataclass
class DemoConfig:
    out: str = "demo_output"
    task: TaskName = "sorting"
    # Sorting rule the demonstrations are collected and scored under; None: the task's default (prose, the
    # rule whose held-out objects the training data can answer: sim/sorting.py). Saved resolved.
    rule: Rule | None = None
    episodes_per_config: int | None = None  # None: the task's DEMO_EPISODES_PER_CONFIG (saved resolved)
    steps: int | None = None  # per method, the methods side by side; None: the task's DEMO_STEPS (saved resolved)
    batch_size: int = 8
    # Train on every demonstration: the held-out *configurations* measure generalisation. A random 20 %
    # validation split left 3 of the 40 configurations out of training entirely (docs/learning.md: ACT's
    # held-out grasp rate 60 % → 95 %, ConceptACT's 80 % → 95 % with all 80 episodes).
    holdout: float = 0.0
    methods: tuple[str, ...] = ("act", "conceptact")
    # The held-out evaluation: 20 episodes round-robin (sorting: 10 configurations × 2), one video kept per
    # method; task None: the demo's task, seed None: the demo's seed. max_steps shortens rollouts (smoke tests).
    eval: EvalConfig = field(default_factory=lambda: EvalConfig(split="eval", episodes=20, video_episodes=1))
    train_eval_episodes: int = 20  # in-distribution comparison: training configurations spread over the split
    seed: int = 0
    configs: tuple[str, ...] | None = None  # training configurations to collect (None: the whole train split)
    # Demonstrator noise in degrees (``conceptact collect --noise``): executed targets perturbed, labels kept.
    noise: float = 0.0
    workers: int | None = None  # processes training/evaluating methods side by side (None: one per method ≤ cores)
    progress: bool = True
    policy: dict = field(default_factory=dict)  # policy overrides (tests shrink the model)

    def __post_init__(self) -> None:
        check_choice("DemoConfig.task", self.task, TaskName)
        check_choice("DemoConfig.rule", self.rule, Rule, optional=True)
        self.eval = EvalConfig.from_dict(self.eval, where="DemoConfig.eval")
        from conceptact.sim.tasks import get_task

        self.rule = get_task(self.task, self.rule).rule
        if self.steps is None:
            self.steps = DEMO_STEPS[self.task]
        if self.episodes_per_config is None:
            self.episodes_per_config = DEMO_EPISODES_PER_CONFIG[self.task]
        if self.eval.rule is not None and get_task(self.task, self.eval.rule).rule != self.rule:
            raise ValueError(
                f"DemoConfig.eval.rule={self.eval.rule!r} differs from DemoConfig.rule={self.rule!r}: the demo "
                "scores under the rule it collects under (set DemoConfig.rule)"
            )
        if self.steps < 1 or self.episodes_per_config < 1:
            raise ValueError("DemoConfig: steps and episodes_per_config must be ≥ 1")
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"DemoConfig: workers={self.workers}, expected ≥ 1 (or None: one per method)")


def run_demo(cfg: DemoConfig) -> dict:
    start = time.perf_counter()
    out = Path(cfg.out)
    dataset = collect_dataset(cfg, out / "dataset")
    report = out / "report"
    workers = worker_count(len(cfg.methods), cfg.workers)
    job_cfg = replace(cfg, progress=False) if workers > 1 else cfg  # the parent shows one bar for all workers
    jobs = [(job_cfg, method, dataset, out) for method in cfg.methods]
    if workers > 1:
        print(f"training and evaluating {', '.join(cfg.methods)} side by side in {workers} processes", flush=True)
    progress = _StepProgress(cfg, out) if workers > 1 and cfg.progress else None
    try:
        outcomes = map_in_processes(_method_job, jobs, workers, on_wait=progress and progress.update)
    finally:
        if progress is not None:
            progress.close()
    results = {m: r for m, (r, _, _) in zip(cfg.methods, outcomes)}
    curves = {m: c for m, (_, c, _) in zip(cfg.methods, outcomes)}
    beliefs = {m: b for m, (_, _, b) in zip(cfg.methods, outcomes) if any(b.values())}
    from conceptact.experiments.plots import plot_concept_curves, plot_training_curves

    plot_training_curves(curves, report / "training_curves.png")
    if beliefs:
        plot_concept_curves(beliefs, report / "concept_curves.png")
    summary = {
        "methods": results,
        "task": cfg.task,
        "rule": cfg.rule,
        "wall_time_s": round(time.perf_counter() - start, 1),
        "config": asdict(cfg),
    }
    atomic_write_bytes(report / "summary.json", json.dumps(summary, indent=2).encode())
    atomic_write_bytes(report / SUMMARY_MD, summary_markdown(summary).encode())
    return summary


SUMMARY_MD = "summary.md"


def summary_markdown(summary: dict) -> str:
    """``report/summary.md``: the side-by-side table the demo prints, with what it ran and how to read it."""
    cfg = summary["config"]
    return "\n".join(
        [
            f"# conceptact demo: {summary['task']}, rule {summary['rule']}, seed {cfg['seed']}",
            "",
            f"{cfg['steps']} training steps per method, {cfg['episodes_per_config']} demonstrations per training "
            "configuration; held-out configurations are object types never seen in training.",
            "",
            "```text",
            format_table(summary),
            "```",
            "",
            "Each run is one draw of the seed and of the CPU's float rounding; the spread of these figures over "
            "draws is measured in docs/learning.md, section 'Every draw'.",
            "",
            *reach_markdown({m: r["reach"] for m, r in summary["methods"].items() if r.get("reach")}),
            "",
            *ranges_markdown(cfg, list(summary["methods"])),
            "",
        ]
    )


def _method_job(job: tuple) -> tuple[dict, list[dict], dict]:
    """Train one method and evaluate it (a worker's whole share of the demo)."""
    cfg, method, dataset, out = job
    run_dir = train_method(cfg, method, dataset, out / "runs" / method)
    return evaluate_method(cfg, method, run_dir, out / "report")


class _StepProgress:
    """One bar over the training steps of every worker's run, read from their metrics.jsonl."""

    def __init__(self, cfg: DemoConfig, out: Path):
        from tqdm import tqdm

        self.runs = [out / "runs" / m for m in cfg.methods]
        self.bar = tqdm(total=cfg.steps * len(cfg.methods), unit="step", desc="training", dynamic_ncols=True)

    def update(self) -> None:
        from conceptact.training.logger import read_metrics

        done = 0
        for run in self.runs:
            try:
                steps = [r["step"] for r in read_metrics(run) if r.get("split") == "train"]
            except (FileNotFoundError, ValueError):
                steps = []  # not started yet, or a line being written
            done += max(steps, default=0)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def collect_dataset(cfg: DemoConfig, path: Path) -> Path:
    from conceptact.experiments.sweep.collection import ensure_demonstrations

    return ensure_demonstrations(
        cfg.task, path, cfg.episodes_per_config, cfg.configs, cfg.seed, cfg.progress, rule=cfg.rule, noise=cfg.noise
    )


def train_method(cfg: DemoConfig, method: str, dataset: Path, run_dir: Path) -> Path:
    from conceptact.training import TrainConfig, train

    if run_dir.exists():
        shutil.rmtree(run_dir)  # the demo's own output from an earlier run
    tcfg = TrainConfig(
        datasets=[str(dataset)],
        method=method,
        preset="cpu",
        steps=cfg.steps,
        batch_size=cfg.batch_size,
        holdout=cfg.holdout,
        seed=cfg.seed,
        out=str(run_dir),
        policy=dict(cfg.policy),
        log_every=max(1, min(50, cfg.steps // 10)),
        val_every=max(1, cfg.steps // 5),
        save_every=cfg.steps,
        progress=cfg.progress,
    )
    print(f"training {method} for {cfg.steps} steps (batch {cfg.batch_size}) → {run_dir}", flush=True)
    result = train(tcfg)
    print(
        f"  {method}: final loss {result.last_metrics.get('loss', float('nan')):.3f}, "
        f"{result.samples_per_s:.1f} samples/s",
        flush=True,
    )
    return run_dir


def evaluate_method(cfg: DemoConfig, method: str, run_dir: Path, report: Path) -> tuple[dict, list[dict], dict]:
    """Held-out configurations (with videos) and training configurations, both without concepts, and where the
    policy looks on its training data (as its training measured it at the last step, with these weights): the
    summary, the training records, and the concept curves ({} for ACT).
    """
    from conceptact.evaluation import evaluate_policy
    from conceptact.evaluation.reach import from_metrics
    from conceptact.policies import load_policy
    from conceptact.sim import get_task
    from conceptact.training.checkpoint import resolve_policy_dir
    from conceptact.training.logger import read_metrics

    policy = load_policy(resolve_policy_dir(run_dir))
    videos = report / "videos" / method
    if videos.exists():
        shutil.rmtree(videos)
    held_out_cfg = cfg.eval.replace(
        task=cfg.eval.task or cfg.task,
        rule=cfg.rule,
        seed=cfg.seed if cfg.eval.seed is None else cfg.eval.seed,
        video_dir=str(videos) if cfg.eval.video_dir is None else cfg.eval.video_dir,
    )
    held_out = evaluate_policy(policy, held_out_cfg, progress=cfg.progress)
    seen = get_task(held_out_cfg.task, cfg.rule).spread_configurations("train", cfg.train_eval_episodes)
    in_dist_cfg = held_out_cfg.replace(
        split="train", configs=tuple(c.id for c in seen), episodes=cfg.train_eval_episodes, video_dir=None
    )
    in_dist = evaluate_policy(policy, in_dist_cfg, progress=cfg.progress)
    atomic_write_bytes(report / f"eval_{method}.json", json.dumps(held_out.to_dict(), indent=2).encode())
    atomic_write_bytes(report / f"eval_{method}_train_configs.json", json.dumps(in_dist.to_dict(), indent=2).encode())
    print(
        f"  {method}: held-out grasp {held_out.grasp_rate:.0%}, success {held_out.success_rate:.0%} "
        f"({held_out.n_episodes} episodes); training configurations grasp {in_dist.grasp_rate:.0%}, "
        f"success {in_dist.success_rate:.0%}",
        flush=True,
    )
    summary = {**held_out.record(), "train_configs": in_dist.record()}
    records = read_metrics(run_dir)
    logged = [r for r in map(from_metrics, records) if r is not None]
    if logged:  # none on a one-episode toy dataset: no episode to swap with
        summary["reach"] = logged[-1]
    beliefs = {"held-out": held_out.concept_curve(), "training configs": in_dist.concept_curve()}
    return summary, records, beliefs


def format_table(summary: dict) -> str:
    """Held-out and training-configuration results side by side, one row per method."""
    head = f"{'':<14}{'held-out configurations':^32}  {'training configurations':^32}"
    cols = f"{'mean score':>12}{'success':>9}{'grasp':>7}{'eps':>4}"
    rows = [head, f"{'method':<14}{cols}  {cols}"]
    for method, r in summary["methods"].items():
        cells = []
        for part in (r, r.get("train_configs")):
            if part is None:
                cells.append(" " * 32)
                continue
            cells.append(
                f"{part['mean_score']:>8.2f}/{part['max_score']:<3}{part['success_rate']:>9.0%}"
                f"{part['grasp_rate']:>7.0%}{part['episodes']:>4}"
            )
        rows.append(f"{method:<14}{cells[0]}  {cells[1]}")
    rows.append(f"wall time {summary['wall_time_s'] / 60:.1f} min")
    looks = [(m, r["reach"]["first"]) for m, r in summary["methods"].items() if r.get("reach")]
    if looks:
        rows.append("where it looks, first frame (chunk moved by swapping images / state, share of its spread):")
        for method, f in looks:
            away = f["images"] < LOOKS_AWAY_BELOW
            flag = "  ← looks little at the images: reaches from the arm's state" if away else ""
            rows.append(f"  {method:<12}{f['images']:>6.2f} / {f['state']:.2f}{flag}")
    for method, r in summary["methods"].items():
        for label, part in (("held-out", r), ("training", r.get("train_configs"))):
            if part is not None:
                rows += ["", *_per_object_block(method, label, part)]
    return "\n".join(rows)


def _per_object_block(method: str, label: str, part: dict) -> list[str]:
    from conceptact.evaluation.results import format_per_object

    acc = part.get("concept_accuracy") or {}
    first = (", first-query concept accuracy " + ", ".join(f"{k} {v:.0%}" for k, v in acc.items())) if acc else ""
    return [f"{method}, {label} configurations{first}", format_per_object(part.get("per_object", {}))]
