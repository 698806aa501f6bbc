"""``conceptact collect --task T --split S --episodes-per-config N --out DIR``: scripted demos → LeRobot v3.0.

The recording itself is ``conceptact.sim.collect.collect_demonstrations`` (see its module docstring).
"""

from __future__ import annotations

from pathlib import Path

from conceptact.cli.choices import SPLITS, TASKS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "collect", help="record scripted demonstrations as a LeRobot dataset", description=__doc__.splitlines()[0]
    )
    p.add_argument("--task", choices=TASKS, required=True, help="the simulated task")
    p.add_argument(
        "--split", choices=(*SPLITS, "all"), default="train", help="configurations to record (eval: the held-out)"
    )
    p.add_argument("--episodes-per-config", type=int, default=1, metavar="N", help="demonstrations per configuration")
    p.add_argument("--out", type=Path, required=True, help="dataset directory to create")
    p.add_argument("--rule", default=None, help="sorting rule variant: prose (default) or formula")
    p.add_argument("--configs", nargs="+", default=None, metavar="ID", help="only these configurations")
    p.add_argument("--seed", type=int, default=0, help="seeds the demonstrator and the initial states")
    p.add_argument("--image-size", type=int, nargs=2, default=(96, 128), metavar=("H", "W"), help="camera frames")
    p.add_argument("--video-codec", choices=("av1", "h264"), default="av1", help="how the camera videos are stored")
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="DEG",
        help="perturb the executed arm-joint targets by correlated noise of this std in degrees (DART); the "
        "recorded actions stay the demonstrator's corrections (0: off; 1 deg moves the hand ≈ 4 mm)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes running the demonstrator (default: one per core from 8 episodes on); same demonstrations",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.cli.main import CLIError
    from conceptact.sim.collect import DemonstratorFailed, collect_demonstrations

    try:
        summary = collect_demonstrations(
            args.task,
            args.out,
            split=args.split,
            episodes_per_config=args.episodes_per_config,
            configs=args.configs,
            seed=args.seed,
            rule=args.rule,
            image_size=tuple(args.image_size),
            video_codec=args.video_codec,
            overwrite=args.overwrite,
            progress=not args.no_progress,
            workers=args.workers,
            noise=args.noise,
        )
    except DemonstratorFailed as err:
        raise CLIError(str(err)) from None
    print(summary)
    return 0
