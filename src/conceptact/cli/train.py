"""``conceptact train``: train a policy on one or more LeRobot v3.0 datasets.

Unknown ``--key=value`` arguments are config overrides: ``--policy.chunk_size=50`` for the policy,
``--eval.episodes=5`` for the periodic evaluation (``EvalConfig``), ``--batch_size=16`` (or
``--train.batch_size=16``) for training fields.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    from conceptact.training.config import TrainConfig

    d = TrainConfig()  # the defaults shown below are the config's own
    p = sub.add_parser(
        "train",
        help="train a policy (dotted overrides: --policy.FIELD=VALUE, --FIELD=VALUE)",
        description=__doc__.split("\n\n")[0].replace("``", "") + "\n\n" + OVERRIDES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--dataset",
        action="append",
        default=None,
        metavar="DIR",
        help="LeRobot dataset (repeatable); required unless --resume or --config names a run that has them",
    )
    p.add_argument(
        "--method", default=None, help=f"act | conceptact | conceptact-heads | lav-act (default: {d.method})"
    )
    p.add_argument("--preset", default=None, help=f"paper | cpu (default: {d.preset})")
    p.add_argument("--steps", type=int, default=None, help=f"optimiser steps (default: {d.steps})")
    p.add_argument("--out", default=None, metavar="RUN_DIR", help=f"run directory to create (default: {d.out})")
    p.add_argument("--seed", type=int, default=None, help=f"(default: {d.seed})")
    p.add_argument(
        "--data-fraction",
        type=float,
        default=None,
        help=f"seeded fraction of episodes to train on (default: {d.data_fraction})",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help=f"rollouts in simulation every N steps (default: {d.eval_every}: off)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help=f"episodes per evaluation (--eval.episodes; default: {d.eval.episodes})",
    )
    p.add_argument(
        "--eval-task", default=None, help="sorting | ordering (--eval.task; default: inferred from the concepts)"
    )
    p.add_argument("--config", default=None, metavar="FILE", help="a saved run config (RUN_DIR/config.json)")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run, accepts_overrides=True)


OVERRIDES = """\
Any other --KEY=VALUE is a config override, checked before anything is written:
  --policy.FIELD=VALUE   the policy config (conceptact params --method M lists the fields)
  --eval.FIELD=VALUE     the periodic evaluation (EvalConfig)
  --FIELD=VALUE          a training field (TrainConfig), also as --train.FIELD=VALUE
Values parse as JSON (numbers, true/false, null, [lists]), else as strings."""


def run(args) -> int:
    from conceptact.training import TrainConfig, apply_overrides, load_run_config, train

    policy_dict = None
    if args.resume:
        cfg, policy_dict = load_run_config(args.resume)
        cfg.out = str(Path(args.resume))
    elif args.config:
        cfg, policy_dict = load_run_config(args.config)
    else:
        cfg = TrainConfig()
    flags = {
        "datasets": args.dataset,
        "method": args.method,
        "preset": args.preset,
        "steps": args.steps,
        "out": args.out,
        "seed": args.seed,
        "data_fraction": args.data_fraction,
        "eval_every": args.eval_every,
    }
    evals = {k: v for k, v in {"episodes": args.eval_episodes, "task": args.eval_task}.items() if v is not None}
    changed = evals or any(v is not None for k, v in flags.items() if k not in ("steps", "datasets"))
    if args.resume and changed:
        raise ValueError("--resume continues a run as configured; only --steps (and --dataset) may change")
    values = {**cfg.to_dict(), **{k: v for k, v in flags.items() if v is not None}}
    values["eval"] = {**values["eval"], **evals}
    if args.no_progress:
        values["progress"] = False
    cfg = apply_overrides(TrainConfig.from_dict(values), args.overrides)
    if args.overrides and any(o.startswith("--policy.") for o in args.overrides) and policy_dict is not None:
        raise ValueError("policy overrides can't change a saved policy config (--config/--resume)")
    if not cfg.datasets:
        raise ValueError("no dataset given: pass --dataset DIR (one or more)")
    from conceptact.cli.main import saying_where_stopped

    with saying_where_stopped(lambda: stopped_at(cfg)):  # the trainer kept the step it was stopped in
        result = train(cfg, resume=bool(args.resume), policy_config_dict=policy_dict)
    if result.already_complete:
        print(
            f"{result.run_dir}: already complete at {result.step} steps ({result.checkpoint}); "
            f"pass --steps N with N > {result.step} to train further"
        )
        return 0
    m = result.last_metrics
    print(
        f"trained {cfg.method} for {result.step} steps → {result.checkpoint}  "
        f"(loss {m.get('loss', float('nan')):.4f}, {result.samples_per_s:.1f} samples/s)"
    )
    return 0


def stopped_at(cfg) -> str:
    """Where a stopped run can go on from: its last checkpoint, and the command that resumes it."""
    from conceptact.run_layout import eval_path
    from conceptact.training.checkpoint import CheckpointError, last_checkpoint
    from conceptact.training.trainer import eval_due

    run = Path(cfg.out)
    try:
        checkpoint = last_checkpoint(run)
    except CheckpointError:
        return f"stopped before the first checkpoint of {run}: nothing to resume; run the same command to start again"
    step = int(checkpoint.name)
    cut = eval_due(cfg, step) and not eval_path(run, step).is_file()
    then = f" (the evaluation at step {step} that the stop cut short runs first)" if cut else ""
    return f"stopped at step {step}, kept in {checkpoint}; continue with: conceptact train --resume {run}{then}"
