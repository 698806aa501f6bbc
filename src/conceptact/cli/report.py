"""``conceptact report DIR [--reps N] [--seed S] [--confidence C] [--json]``: a sweep's tables and plots.

Reads ``DIR/results.parquet``, ``DIR/sweep.json`` and each cell's ``eval.json``, and writes ``DIR/report/``
(report.md, report.json and PNG plots; derived artifacts, replaced on every run): probability of
improvement, optimality gap, IQM and mean with stratified-bootstrap intervals, and concept accuracy.
Prints the probability-of-improvement table, or report.json with ``--json``.
"""

from __future__ import annotations

import json
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="tables and plots of a sweep directory", description=__doc__.splitlines()[0]
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="a sweep's output directory (holds results.parquet)")
    p.add_argument("--reps", type=int, default=2000, metavar="N", help="bootstrap resamples (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap's generator (default 0)")
    p.add_argument(
        "--confidence", type=float, default=0.95, metavar="C", help="interval coverage in (0, 1) (default 0.95)"
    )
    p.add_argument("--json", action="store_true", help="print report.json to stdout instead of the table")
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.experiments.report import REPORT_DIR, poi_markdown, write_report

    demo_summary = args.dir / REPORT_DIR / "summary.md"
    if not (args.dir / "results.parquet").exists() and demo_summary.is_file():  # a `conceptact demo` output
        print(demo_summary.read_text(), end="")
        return 0

    report = write_report(args.dir, reps=args.reps, confidence=args.confidence, seed=args.seed)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"wrote {args.dir / REPORT_DIR / 'report.md'}")
    print("\nProbability of improvement (sample efficiency):\n")
    print(poi_markdown(report))
    return 0
