"""Means along training per method and fraction, each finished cell's scores, and the learning curves' data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conceptact.experiments.report.views import _ok
from conceptact.experiments.sweep.status import cell_times
from conceptact.machine import machine_label, read_machines


def mean_scores(rows: list[dict], tasks: list[str], methods: list[str]) -> dict:
    """``{task: {"steps": [...], "rows": [{method, fraction, seeds, score, success}]}}``: per method and data
    fraction (the sweep's order, larger fraction first), the mean over seeds of the normalised held-out score
    and of the success rate at each evaluation step, lists aligned with ``steps`` (None: no seed evaluated
    there), and how many seeds each score mean is over: the learning curves' numbers, fraction by fraction.
    """
    ok = _ok(rows)
    out = {}
    for task in tasks:
        mine = [r for r in ok if r["task"] == task]
        steps = sorted({r["step"] for r in mine})
        curves = {}  # fraction -> (score curves, success curves), larger fraction first
        for fraction in sorted({r["fraction"] for r in mine}, reverse=True):
            at = [r for r in mine if r["fraction"] == fraction]
            curves[fraction] = (
                _curves(methods, at, "step", "normalized_score"),
                _curves(methods, at, "step", "success_rate"),
            )
        out[task] = {
            "steps": steps,
            "rows": [
                {
                    "method": m,
                    "fraction": fraction,
                    "seeds": [len(score[m].get(step, [])) for step in steps],
                    "score": [_mean(score[m].get(step)) for step in steps],
                    "success": [_mean(success.get(m, {}).get(step)) for step in steps],
                }
                for m in methods
                for fraction, (score, success) in curves.items()
                if m in score
            ],
        }
    return out


def _mean(values: list[float] | None) -> float | None:
    return float(np.mean(values)) if values else None


def per_cell_scores(rows: list[dict], tasks: list[str], methods: list[str], sweep_dir: Path) -> dict:
    """``{task: {"steps": [...], "cells": [{cell, task, method, fraction, seed, scores, train_s, trained_on}]}}``:
    every finished cell's normalised score at each evaluation, by method (the sweep's order), larger
    fraction first, then the order the cells finished in. ``trained_on``: the machines its run recorded, in
    the order it trained on them (empty for a run from before they were recorded).
    """
    cells: dict[str, dict] = {}
    for r in _ok(rows):
        c = cells.setdefault(
            r["cell"],
            {"cell": r["cell"], "task": r["task"], "method": r["method"], "fraction": r["fraction"], "seed": r["seed"]},
        )
        c.setdefault("scores", {})[r["step"]] = r["normalized_score"]
    times = cell_times(rows)
    rank = {m: i for i, m in enumerate(methods)}
    out = {}
    for task in tasks:
        mine = sorted(
            (c for c in cells.values() if c["task"] == task),
            key=lambda c: (rank.get(c["method"], len(rank)), -c["fraction"]),
        )
        steps = sorted({step for c in mine for step in c["scores"]})
        for c in mine:  # a list aligned with ``steps`` (None: not evaluated), not a dict: JSON keys are strings
            c["scores"] = [c["scores"].get(step) for step in steps]
        out[task] = {
            "steps": steps,
            "cells": [
                {
                    "train_s": times[c["cell"]]["train"] if c["cell"] in times else None,
                    **c,
                    "trained_on": _trained_on(sweep_dir, c["cell"]),
                }
                for c in mine
            ],
        }
    return out


def _trained_on(sweep_dir: Path, cell: str) -> list[str]:
    return list(dict.fromkeys(machine_label(m) for m in read_machines(sweep_dir / "runs" / cell)))


def _curves(methods: list[str], rows: list[dict], x: str, y: str) -> dict[str, dict]:
    """{method: {x: [y over seeds]}}, for the methods with any non-null y."""
    out: dict[str, dict] = {}
    for r in rows:
        if r[y] is not None:
            out.setdefault(r["method"], {}).setdefault(r[x], []).append(r[y])
    return {m: out[m] for m in methods if m in out}
