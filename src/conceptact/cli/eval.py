"""``conceptact eval --checkpoint DIR --task T [--split eval]``: closed-loop rollouts of a saved policy.

Prints per-configuration scores and the mean, and writes ``eval.json`` (default ``DIR/eval.json``; a derived
artifact, replaced atomically on every run): the aggregates, the settings used, and per episode the
configuration, seed, score, steps, grasp/success and the policy's final concept predictions. The policy
never receives concepts. ``--video DIR`` writes one mp4 per episode (both cameras, score, concepts).

``--intervene CLASS=VALUE`` (repeatable; VALUE may be ``uniform``, and ``all=uniform`` ablates every class)
forces ConceptACT's concept attention for every rollout and records per episode whether the outcome followed
(``policies/common/interventions.py``, ``evaluation/interventions.py``); its results go to
``DIR/eval_CLASS=VALUE.json`` by default, so the policy's own ``eval.json`` stays as it was.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from conceptact.cli.choices import SPLITS, TASKS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "eval", help="evaluate a policy checkpoint in simulation", description=__doc__.splitlines()[0]
    )
    p.add_argument(
        "--checkpoint",
        type=Path,
        required=True,
        help="policy checkpoint directory, a training checkpoint, or a run directory (its last checkpoint)",
    )
    p.add_argument("--task", choices=TASKS, required=True)
    p.add_argument(
        "--split",
        choices=(*SPLITS, "all"),
        default="eval",
        help="configurations to cycle through (default: the held-out eval split)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="N",
        help="episodes in total, round-robin over the configurations (default: one per configuration)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--temporal-ensemble",
        type=float,
        default=None,
        metavar="M",
        help="query every step and ensemble overlapping chunks with weights exp(-M*i) (ACT: 0.01)",
    )
    mode.add_argument(
        "--n-action-steps",
        type=int,
        default=None,
        metavar="K",
        help="execute K actions of each chunk before querying again (default: the checkpoint's)",
    )
    p.add_argument("--video", type=Path, default=None, metavar="DIR", help="write one mp4 per episode here")
    p.add_argument("--json", action="store_true", help="print eval.json to stdout instead of the table")
    p.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="results file (default DIR/eval.json)")
    p.add_argument(
        "--rule",
        default=None,
        help="sorting rule variant: prose or formula (default: the rule the policy was trained under, else prose)",
    )
    p.add_argument("--configs", nargs="+", default=None, metavar="ID", help="only these configurations")
    p.add_argument(
        "--batch",
        type=int,
        default=1,
        metavar="N",
        help="step N episodes in lockstep, one batched policy call per step (faster; scores agree in distribution)",
    )
    p.add_argument("--max-steps", type=int, default=None, metavar="T", help="override the task's episode length")
    p.add_argument(
        "--image-size",
        type=int,
        nargs=2,
        default=None,
        metavar=("H", "W"),
        help="camera render size (default: the policy's image_size, so nothing is resized)",
    )
    p.add_argument(
        "--intervene",
        action="append",
        default=None,
        metavar="CLASS=VALUE",
        help="force a concept of a ConceptACT policy at every query (repeatable): target=B, color=red, "
        "CLASS=uniform (ablate the class) or all=uniform; eval.json records whether each episode followed",
    )
    p.add_argument("--device", default="auto", help="cpu, cuda, cuda:N or auto (CUDA when available)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.evaluation import EvalConfig, evaluate_policy
    from conceptact.policies import load_policy
    from conceptact.policies.common.interventions import parse_interventions
    from conceptact.training.checkpoint import resolve_policy_dir

    interventions = parse_interventions(args.intervene)
    args.checkpoint = resolve_policy_dir(args.checkpoint)
    config = EvalConfig(  # validates every value (episodes ≥ 1, …) with the flag's field named
        task=args.task,
        split=args.split,
        episodes=args.episodes,
        seed=args.seed,
        rule=_rule(args.checkpoint, args.task, args.rule),
        configs=args.configs,
        batch=args.batch,
        n_action_steps=args.n_action_steps,
        temporal_ensemble=args.temporal_ensemble,
        max_steps=args.max_steps,
        image_size=args.image_size,
        video_dir=args.video,
        interventions=interventions,
    )
    policy = load_policy(args.checkpoint, map_location=_device(args.device))
    result = evaluate_policy(policy, config, progress=not args.no_progress and not args.json)
    report = result.to_dict()
    report["settings"]["checkpoint"] = str(args.checkpoint)
    out = args.out or args.checkpoint / default_name(interventions)
    text = json.dumps(report, indent=2)
    from conceptact.atomic import atomic_write_bytes

    atomic_write_bytes(Path(out), (text + "\n").encode())
    if args.json:
        print(text)
        return 0
    print(
        f"{result.task} / {result.split}: {result.n_episodes} episodes of {args.checkpoint} "
        f"({result.wall_time_s:.1f} s)"
    )
    print(result.format_table())
    print(f"wrote {out}" + (f" and {result.n_episodes} videos in {args.video}" if args.video else ""))
    return 0


def default_name(interventions: dict[str, str]) -> str:
    """``eval.json``, or ``eval_target=B_color=red.json`` for an intervened evaluation."""
    return "eval" + "".join(f"_{k}={v}" for k, v in interventions.items()) + ".json"


def _rule(checkpoint: Path, task: str, asked: str | None) -> str | None:
    """The rule to score under: the one asked for, else the one the policy learnt; warn when they differ."""
    from conceptact.sim.tasks import get_task
    from conceptact.training.checkpoint import read_training_data

    trained = read_training_data(checkpoint) or {}
    learnt = trained.get("rule") if trained.get("task") == task else None
    if asked is None:
        return learnt
    rule = get_task(task, asked).rule
    if learnt is not None and rule != learnt:
        print(
            f"warning: scoring under the {task} rule {rule!r}, but {checkpoint} was trained on data collected "
            f"under {learnt!r}: its targets follow that rule",
            file=sys.stderr,
        )
    return asked


def _device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return name
