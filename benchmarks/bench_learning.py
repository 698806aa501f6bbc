"""Held-out score per CPU-minute: train one configuration for a wall-clock budget, evaluating as it goes.

    .venv/bin/python benchmarks/bench_learning.py --dataset outputs/demos80 --method act --minutes 20 \
        --eval-every-min 5 --label baseline [--policy.FIELD=VALUE ...] [--FIELD=VALUE ...]
    .venv/bin/python benchmarks/bench_learning.py --table outputs/learning/results.jsonl   # markdown table

It trains through ``conceptact.training.train`` (what ``conceptact train`` runs) at the ``cpu`` preset plus
the given overrides. The budget is training time only: a short calibration run measures the step time and
sets ``steps`` and ``eval_every`` from the minutes (so ``--train.lr_schedule=cosine`` ends its decay at the
budget). Every ``--eval-every-min`` it rolls out ``--eval-episodes`` held-out episodes; at the end it
evaluates the final checkpoint on ``--final-episodes`` held-out episodes (round-robin over the 10 held-out
configurations) and as many training-configuration episodes, and prints grasp / success / score vs minutes,
the median hand error at closing and the per-object table (grasp, placed, correct area, where the object
ended, what the concepts read at the first query). One JSON line per run is appended to
``OUT/results.jsonl``.

``--evaluate RUN_DIR`` skips training and gives a finished run (a demo's, a `conceptact train` run's) the
same final evaluation, so runs trained elsewhere land in the same table on the same episode seeds.

``--steps N`` fixes the number of steps instead (the calibration then only sets the evaluation interval).
Two runs can share the machine, each on one core, as ``conceptact demo`` runs its methods: start both with
``CONCEPTACT_PROCESSES=2`` (``conceptact/workers.py``); compare them by steps, not minutes.
"""

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from conceptact.evaluation import EvalConfig, evaluate_policy
from conceptact.evaluation.results import format_per_object
from conceptact.policies import load_policy
from conceptact.sim import get_task
from conceptact.training import TrainConfig, apply_overrides, load_run_config, train
from conceptact.training.checkpoint import resolve_policy_dir
from conceptact.training.logger import read_metrics


def table(path: Path) -> str:
    """The ablation table (markdown) from ``results.jsonl``: one row per run, in the order they ran."""
    rows = [
        "| run | step (ms) | steps | held-out grasp / success along training (min: grasp, success) "
        "| final held-out (20 ep): grasp, success, score, closing mm | training configs (20 ep) "
        "| held-out objects (first query's commonest reading) | first-query concept accuracy, training configs |",
        "| --- | ---: | ---: | --- | --- | --- | --- | --- |",
    ]
    for line in path.read_text().splitlines():
        r = json.loads(line)
        curve = ", ".join(f"{c['minutes']:.0f}: {c['grasp_rate']:.0%} {c['success_rate']:.0%}" for c in r["curve"])
        cells = []
        for part in (r["held_out"], r["train_configs"]):
            mm = part.get("median_closing_error_mm")
            cells.append(
                f"{part['grasp_rate']:.0%}, {part['success_rate']:.0%}, {part['mean_score']:.2f}, "
                f"{'-' if mm is None else f'{mm:.0f}'}"
            )
        last = r["curve"][-1] if r["curve"] else None  # measured in the run itself, not the calibration
        ms = last["minutes"] * 60e3 / last["step"] if last else r["step_ms"]
        objects = per_object_cell(r["held_out"].get("per_object", {}))
        concepts = ", ".join(f"{k} {v:.0%}" for k, v in r["train_configs"].get("concept_accuracy", {}).items())
        rows.append(
            f"| {r['label']} | {ms:.0f} | {r['steps']} | {curve} | {cells[0]} | {cells[1]} | {objects or '-'} "
            f"| {concepts or '-'} |"
        )
    return "\n".join(rows)


def per_object_cell(rows: dict) -> str:
    """Held-out object types: grasped / to the right area / where they went / what the first query read."""
    parts = []
    for name, r in rows.items():
        if not r.get("held_out"):
            continue
        n = r["episodes"]
        areas = " ".join(f"{a}:{k}" for a, k in r.get("areas", {}).items() if a != "None")
        reads = " ".join(
            f"{cls} {max(counts, key=counts.get)} {max(counts.values())}/{n}"
            for cls, counts in r.get("first_query", {}).items()
            if cls in ("color", "shape", "target")
        )
        parts.append(
            f"{name}: grasp {round(r['grasp_rate'] * n)}/{n}, right {round(r['success_rate'] * n)}/{n} "
            f"({areas or 'none placed'})" + (f"; reads {reads}" if reads else "")
        )
    return "<br>".join(parts)


def parse() -> tuple[argparse.Namespace, list[str]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", action="append", help="training data (not needed with --evaluate)")
    p.add_argument("--task", default="sorting", choices=("sorting", "ordering"), help="the task evaluated in")
    p.add_argument(
        "--evaluate", type=Path, default=None, metavar="RUN_DIR", help="evaluate this finished run instead of training"
    )
    p.add_argument("--method", default="act")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--minutes", type=float, default=20.0, help="training-time budget")
    p.add_argument("--steps", type=int, default=None, help="train this many steps instead (no calibration)")
    p.add_argument("--eval-every-min", type=float, default=5.0)
    p.add_argument("--eval-episodes", type=int, default=10, help="held-out episodes per periodic evaluation")
    p.add_argument("--final-episodes", type=int, default=20, help="held-out and training episodes at the end")
    execution = p.add_mutually_exclusive_group()
    execution.add_argument("--temporal-ensemble", type=float, default=None, help="evaluate with ensembling (m)")
    execution.add_argument(
        "--n-action-steps", type=int, default=None, help="evaluate executing K actions of each chunk per query"
    )
    p.add_argument("--max-steps", type=int, default=None, help="shorter evaluation episodes (toy runs, tests)")
    p.add_argument("--label", required=True)
    p.add_argument("--out", type=Path, default=Path("outputs/learning"))
    p.add_argument("--seed", type=int, default=0)
    return p.parse_known_args()


def base_config(args, overrides: list[str], out: Path, steps: int) -> TrainConfig:
    cfg = TrainConfig(
        datasets=args.dataset,
        method=args.method,
        preset=args.preset,
        steps=steps,
        seed=args.seed,
        out=str(out),
        progress=False,
        log_every=10,
        save_every=10**9,
        val_every=10**9,
    )
    return apply_overrides(cfg, overrides)


def step_time(args, overrides: list[str], run_root: Path) -> float:
    """Seconds per training step, from steps 10–40 of a throwaway run with the same settings."""
    calib = run_root / "calibration"
    shutil.rmtree(calib, ignore_errors=True)
    train(base_config(args, overrides, calib, steps=40))
    times = {r["step"]: r["train_time_s"] for r in read_metrics(calib) if r["split"] == "train"}
    shutil.rmtree(calib, ignore_errors=True)
    return (times[40] - times[10]) / 30


def final_evaluation(policy, args) -> tuple:
    """The run's final weights on ``--final-episodes`` held-out episodes and as many training-configuration
    episodes (spread over the split), on fixed seeds so every run and lever sees the same initial states.
    """
    final = EvalConfig(
        task=args.task,
        episodes=args.final_episodes,
        temporal_ensemble=args.temporal_ensemble,
        n_action_steps=args.n_action_steps,
        max_steps=args.max_steps,
    )
    held = evaluate_policy(policy, final.replace(seed=1000), progress=False)
    spread = get_task(args.task).spread_configurations("train", args.final_episodes)
    seen = evaluate_policy(
        policy, final.replace(split="train", configs=tuple(c.id for c in spread), seed=2000), progress=False
    )
    return held, seen


def train_run(args, overrides: list[str], run_root: Path) -> tuple[float, int, float]:
    """Calibrate, then train into RUN_ROOT/run with periodic held-out evaluations: (s/step, steps, wall s)."""
    seconds = step_time(args, overrides, run_root)
    steps = args.steps or max(1, round(args.minutes * 60 / seconds))
    eval_every = max(1, round(args.eval_every_min * 60 / seconds))
    print(
        f"[{args.label}] {seconds * 1e3:.0f} ms/step → {steps} steps in {args.minutes} min, "
        f"evaluating every {eval_every} steps",
        flush=True,
    )
    cfg = base_config(args, overrides, run_root / "run", steps)
    cfg.eval_every, cfg.val_every = eval_every, eval_every
    cfg.eval = EvalConfig(task=args.task, episodes=args.eval_episodes, max_steps=args.max_steps)
    cfg.save_every = steps
    tic = time.perf_counter()
    train(cfg)
    return seconds, steps, time.perf_counter() - tic


def main() -> None:
    if "--table" in sys.argv:
        print(table(Path(sys.argv[sys.argv.index("--table") + 1])))
        return
    args, overrides = parse()
    if args.evaluate is not None:  # an existing run (e.g. a demo's): evaluate it as if this tool had trained it
        run = args.evaluate
        saved, _ = load_run_config(run)
        args.method = saved.method
        seconds, steps, wall = float("nan"), saved.steps, float("nan")
        overrides = overrides or [f"--policy.{k}={v}" for k, v in saved.policy.items()]
    else:
        run_root = args.out / args.label
        shutil.rmtree(run_root, ignore_errors=True)
        run_root.mkdir(parents=True)
        seconds, steps, wall = train_run(args, overrides, run_root)
        run = run_root / "run"
    records = read_metrics(run)
    curve = [
        {
            "step": r["step"],
            "minutes": r["train_time_s"] / 60,
            "grasp_rate": r["grasp_rate"],
            "success_rate": r["success_rate"],
            "mean_score": r["mean_score"],
            "closing_mm": r.get("median_closing_error_mm"),
        }
        for r in records
        if r["split"] == "eval"
    ]
    if not curve and args.evaluate is not None:
        train_times = [r["train_time_s"] for r in records if r["split"] == "train"]
        seconds = train_times[-1] / steps if train_times else seconds
    val = [r for r in records if r["split"] == "val"]
    held, seen = final_evaluation(load_policy(resolve_policy_dir(run)), args)
    result = {
        "label": args.label,
        "method": args.method,
        "task": args.task,
        "overrides": overrides,
        "step_ms": seconds * 1e3,
        "steps": steps,
        "minutes": args.minutes,
        "wall_s": wall,
        "curve": curve,
        "val_l1": val[-1].get("l1_loss") if val else None,
        "temporal_ensemble": args.temporal_ensemble,
        "n_action_steps": args.n_action_steps,
        "execution": {k: held.settings.get(k) for k in ("n_action_steps", "temporal_ensemble_coeff")},  # as run
        "held_out": held.record(),
        "train_configs": seen.record(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "results.jsonl").open("a") as f:
        f.write(json.dumps(result) + "\n")
    print(f"{'minutes':>8}{'step':>7}{'grasp':>7}{'success':>9}{'score':>7}{'closing mm':>12}")
    for c in curve:
        mm = "-" if c["closing_mm"] is None else f"{c['closing_mm']:.1f}"
        print(
            f"{c['minutes']:>8.1f}{c['step']:>7}{c['grasp_rate']:>7.0%}{c['success_rate']:>9.0%}"
            f"{c['mean_score']:>7.2f}{mm:>12}"
        )
    for name, r in (("held-out", held), ("train-configs", seen)):
        mm = r.median_closing_error_mm
        print(
            f"[{args.label}] final {name}: grasp {r.grasp_rate:.0%} success {r.success_rate:.0%} "
            f"score {r.mean_score:.2f}/{r.max_score} closing {'-' if mm is None else f'{mm:.1f} mm'} "
            f"({r.n_episodes} episodes)"
        )
        print(format_per_object(r.per_object()))
    print(f"[{args.label}] val L1 {result['val_l1']}, wall {wall / 60:.1f} min", flush=True)


if __name__ == "__main__":
    main()
