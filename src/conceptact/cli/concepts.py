"""``conceptact concepts show DATASET [--json]``: a dataset's concept schema, coverage and value counts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # loaded where used: `concepts --help` imports nothing heavy
    from conceptact.data.reader import LeRobotDataset


def register(subparsers) -> None:
    p = subparsers.add_parser("concepts", help="inspect concept annotations", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="concepts_command", required=True, metavar="ACTION")
    show = sub.add_parser("show", help="print schema, coverage and per-value counts")
    show.add_argument("dataset", type=Path, help="LeRobot dataset directory")
    show.add_argument("--json", action="store_true", help="machine-readable output")
    show.set_defaults(func=run_show)


def summary(ds: LeRobotDataset) -> dict:
    from conceptact.data.concepts_io import ConceptAnnotations

    ann: ConceptAnnotations | None = ds.concepts
    if ann is None:
        return {
            "dataset": str(ds.root),
            "episodes": ds.num_episodes,
            "schema": None,
            "coverage": None,
            "counts": None,
        }
    return {
        "dataset": str(ds.root),
        "episodes": ds.num_episodes,
        "schema": ann.schema.to_list(),
        "coverage": ann.coverage(ds.num_episodes),
        "counts": ann.value_counts(),
    }


def run_show(args) -> int:
    from conceptact.data.format import CONCEPTS_PATH
    from conceptact.data.reader import LeRobotDataset

    ds = LeRobotDataset(args.dataset, check_videos=False)
    info = summary(ds)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{ds.root}: {ds.num_episodes} episodes, {ds.num_frames} frames")
    if info["schema"] is None:
        print(f"no concept annotations ({CONCEPTS_PATH} absent); add some with `conceptact annotate`")
        return 0
    cov = info["coverage"]
    print(f"coverage: {cov['complete']} complete, {cov['partial']} partial, {cov['none']} unannotated")
    width = max(len(c["name"]) for c in info["schema"])
    for cls in info["schema"]:
        name = cls["name"]
        counts = ", ".join(f"{v} {n}" for v, n in info["counts"][name].items())
        print(f"  {name:<{width}}  {cov['per_class'][name]}/{cov['episodes']} episodes  ({counts})")
    return 0
