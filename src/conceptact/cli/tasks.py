"""``conceptact tasks show sorting|ordering [--rule formula|prose] [--split S] [--json]``: configurations."""

from __future__ import annotations

import json

from conceptact.cli.choices import SPLITS, TASKS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tasks", help="inspect the simulated benchmark tasks", description=__doc__.splitlines()[0]
    )
    sub = p.add_subparsers(dest="tasks_command", required=True, metavar="ACTION")
    show = sub.add_parser("show", help="list a task's configurations with split, target and concepts")
    show.add_argument("task", choices=TASKS)
    show.add_argument("--rule", default=None, help="sorting rule variant: prose (default) or formula")
    show.add_argument("--split", choices=SPLITS, default=None, help="only this split")
    show.add_argument("--json", action="store_true", help="machine-readable output")
    show.set_defaults(func=run_show)


def task_summary(task, split=None) -> dict:
    configs = task.configurations_for(split)
    return {
        "task": task.name,
        "rule": task.rule,
        "max_score": task.max_score,
        "max_episode_steps": task.max_episode_steps,
        "generic_description": task.generic_description,
        "concept_schema": task.concept_schema.to_list(),
        "configurations": [c.to_dict() for c in configs],
    }


def _objects_text(config) -> str:
    return ", ".join(f"{o['color']} {o['shape']}@{o.get('location') or o.get('zone')}" for o in config.objects)


def run_show(args) -> int:
    from conceptact.sim.tasks import get_task

    task = get_task(args.task, args.rule)
    summary = task_summary(task, args.split)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    configs = task.configurations_for(args.split)
    counts = {s: sum(c.split == s for c in configs) for s in SPLITS}
    print(
        f"task {task.name} (rule {task.rule}): {len(configs)} configurations "
        f"({counts['train']} train, {counts['eval']} eval); score 0-{task.max_score}; "
        f"{task.max_episode_steps} steps max"
    )
    target_name = "area" if task.name == "sorting" else "order"
    width = max(len(c.id) for c in configs)
    for c in configs:
        print(f"  {c.id:<{width}}  {c.split:<5}  {target_name} {c.target:<3}  {_objects_text(c)}  | {c.description}")
    return 0
