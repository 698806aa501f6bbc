"""``conceptact sweep FILE|NAME --out DIR``: run a study (every task × method × fraction × seed cell).

``NAME`` is a shipped sweep: ``tiny`` (minutes on a laptop CPU; the tests run it), ``cpu`` (a few hours on
2 cores: a small but real answer, ConceptACT against ACT on sorting), ``cpu-paper`` (the paper's comparison,
both tasks and five methods, at this scale: ≈ 25 h on 2 cores), ``paper`` (the full study, GPU scale). Rerun
the same command to continue an interrupted sweep (``--methods``/``--tasks``: part of it now, the rest
later; ``--status``: how far it is and the time left, safe beside a running sweep); then ``conceptact report DIR``.
``--export DEST`` copies DIR's finished cells, without their weights, into DEST: a sweep directory small enough
to commit, that ``report`` reads and a sweep resumes from (again as the study goes on: it adds what is new).
``--restart-task TASK`` begins one task again (after a change to its ``[per_task]`` entry), its old cells set
aside, the other tasks' kept.
"""

from __future__ import annotations

from pathlib import Path

# Listed here, not read from the package (that import costs seconds on every `conceptact --help`); a test
# checks the list against the shipped files.
SHIPPED = ("tiny", "cpu", "cpu-paper", "paper")


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a study: every cell of a sweep file", description=__doc__.splitlines()[0])
    p.add_argument("sweep", metavar="FILE|NAME", help=f"a sweep TOML file, or a shipped sweep: {', '.join(SHIPPED)}")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep directory (rerun with it to continue)")
    p.add_argument(
        "--methods",
        nargs="+",
        metavar="NAME",
        help="run only these methods' cells now (the sweep's names); the rest later",
    )
    p.add_argument("--tasks", nargs="+", metavar="TASK", help="run only these tasks' cells now")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument(
        "--workers", type=int, default=None, help="local: cells side by side, one core each (default: one per core)"
    )
    p.add_argument("--address", default=None, help="ray: cluster address (default: start a local instance)")
    p.add_argument("--cpus-per-cell", type=float, default=1.0, help="ray: CPUs each cell asks for")
    p.add_argument("--gpus-per-cell", type=float, default=0.0, help="ray: GPUs each cell asks for")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--status",
        action="store_true",
        help="say how far DIR has come, whether a sweep is running in it, and the time left (from its finished "
        "cells' cost); runs nothing",
    )
    p.add_argument("--json", action="store_true", help="with --status: print it as JSON")
    p.add_argument(
        "--export",
        type=Path,
        metavar="DEST",
        help="copy DIR's finished cells (tables, evaluations, logs; no checkpoints) into DEST; runs nothing",
    )
    p.add_argument(
        "--restart-task",
        metavar="TASK",
        help="set TASK's cells in DIR aside (into DIR/superseded/, nothing deleted) so that the sweep runs them "
        "again under the sweep file's [per_task.TASK] entry, keeping the other tasks' cells; runs nothing (refused "
        "while a sweep runs in DIR: stop it first)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.experiments.sweep import run_sweep
    from conceptact.experiments.sweep.config import load_sweep
    from conceptact.experiments.sweep.executors import make_executor

    sweep = load_sweep(args.sweep)
    if args.json and not args.status:
        raise ValueError("--json is for --status (a sweep's own output is its directory: conceptact report DIR)")
    actions = (("--status", args.status), ("--export", args.export), ("--restart-task", args.restart_task))
    asked = [flag for flag, on in actions if on]
    if len(asked) > 1:
        raise ValueError(f"{' and '.join(asked)} each do one thing to DIR and run nothing: ask for one at a time")
    if args.restart_task:
        return _restart(sweep, args)
    if args.status:
        return _status(sweep, args)
    if args.export:
        return _export(args)
    if args.executor == "ray":
        if args.workers is not None:
            raise ValueError("--workers is for --executor local; Ray places cells by --cpus-per-cell/--gpus-per-cell")
        executor = make_executor(
            "ray", address=args.address, cpus_per_cell=args.cpus_per_cell, gpus_per_cell=args.gpus_per_cell
        )
    else:
        executor = make_executor("local", workers=args.workers)
    from conceptact.cli.main import saying_where_stopped

    stopped = (
        f"{args.out}: stopped. Its finished cells are in its table, and a cell under way resumes from its last "
        "checkpoint (with local workers, the step it stopped at): run the same command to go on; --status "
        "says where each cell is"
    )
    with saying_where_stopped(lambda: stopped):  # Ctrl-C, or SIGTERM from a scheduler or a session's end
        summary = run_sweep(
            sweep, args.out, executor, progress=not args.no_progress, methods=args.methods, tasks=args.tasks
        )
    later = f", {summary.left} left for a run without --methods/--tasks" if summary.left else ""
    print(
        f"{args.out}: {summary.skipped + summary.finished}/{summary.cells} cells finished "
        f"({summary.finished} now, {summary.skipped} before), {len(summary.failed)} failed{later}; "
        f"{summary.wall_time_s / 60:.1f} min, {summary.cells_per_hour:.1f} cells/hour"
    )
    for cell, error in summary.failed:
        print(f"  failed {cell}: {error}")
    if summary.failed:
        print("rerun the same command to retry the failed cells")
        return 1
    print(f"next: conceptact report {args.out}")
    return 0


def _status(sweep, args) -> int:
    import json

    from conceptact.experiments.sweep.status import render_status, sweep_status
    from conceptact.threads import available_cores

    status = sweep_status(sweep, args.out, args.workers or available_cores())
    print(json.dumps(status, indent=2) if args.json else render_status(status))
    return 0


def _restart(sweep, args) -> int:
    from conceptact.experiments.sweep.restart import restart_task

    done = restart_task(sweep, args.out, args.restart_task)
    under = f"its new [per_task.{done.task}] entry {done.entry}" if done.changed else "the same settings (unchanged)"
    print(
        f"{args.out}: {done.task}'s {done.finished} finished and {done.other} other cells set aside in {done.aside}; "
        f"the sweep runs them again under {under}, the other tasks' cells are kept"
    )
    print(f"next: conceptact sweep {args.sweep} --out {args.out}")
    return 0


def _export(args) -> int:
    from conceptact.experiments.sweep.export import export_sweep

    done = export_sweep(args.out, args.export)
    print(
        f"{args.export}: {done.cells} finished cells ({done.new} new, {done.updated} updated, {done.unchanged} "
        f"unchanged from {args.out}; {done.kept} kept that {args.out} lacks)"
    )
    print(f"next: conceptact report {args.export}")
    return 0
