"""``conceptact demo``: the main job, end to end with nothing downloaded (see conceptact.experiments.demo)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("demo", help="collect demos, train ACT and ConceptACT (cpu preset), evaluate, report")
    p.add_argument("--out", default="demo_output", help="output folder (its runs/ and report/ are replaced)")
    p.add_argument("--steps", type=int, default=None, help="training steps per method (default: the task's)")
    p.add_argument(
        "--episodes-per-config",
        type=int,
        default=None,
        help="demonstrations per training configuration (default: the task's)",
    )
    p.add_argument("--methods", nargs="+", default=None, help="default: act conceptact")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task", choices=("sorting", "ordering"), default="sorting", help="the benchmark task (sorting)")
    p.add_argument(
        "--rule", choices=("prose", "formula"), default=None, help="sorting rule to collect and score under (prose)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes running methods side by side (default: one per method, up to the cores)",
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.experiments.demo import DemoConfig, format_table, run_demo

    values = {
        "out": args.out,
        "seed": args.seed,
        "task": args.task,
        "rule": args.rule,
        "progress": not args.no_progress,
        "workers": args.workers,
    }
    if args.steps is not None:
        values["steps"] = args.steps
    if args.episodes_per_config is not None:
        values["episodes_per_config"] = args.episodes_per_config
    if args.methods:
        values["methods"] = tuple(args.methods)
    summary = run_demo(DemoConfig(**values))
    print()
    print(format_table(summary))
    print(f"report: {args.out}/report (summary.json, training_curves.png, videos/)")
    return 0
