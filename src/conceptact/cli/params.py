"""``conceptact params``: parameter counts of every method for the paper's two tasks."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("params", help="parameter count of every method for Task 1 (sorting) and Task 2 (ordering)")
    p.add_argument("--preset", default="paper", help="config preset: paper (appendix tables) or cpu")
    p.add_argument("--json", action="store_true", help='print {"sorting": {method: N}, "ordering": {...}}')
    p.set_defaults(func=run)


def run(args) -> int:
    from conceptact.policies.factory import PAPER_PARAMETER_COUNTS, PARAMETER_NOTES, parameter_table

    table = parameter_table(args.preset)
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    methods = list(next(iter(table.values())))
    print(f"{'method':<20}" + "".join(f"{task:>22}" for task in table))
    for m in methods:
        cells = []
        for task in table:
            n = table[task][m]
            ref = PAPER_PARAMETER_COUNTS.get(task, {}).get(m) if args.preset == "paper" else None
            note = f" ({(n - ref) / ref:+.1%} vs paper)" if ref else ""
            cells.append(f"{n / 1e6:>8.2f}M{note:>14}")
        print(f"{m:<20}" + "".join(f"{c:>22}" for c in cells))
    for m in methods:
        if m in PARAMETER_NOTES:
            print(f"{m}: {PARAMETER_NOTES[m]}")
    return 0
