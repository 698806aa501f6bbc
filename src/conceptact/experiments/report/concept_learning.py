"""How early each concept method learns its concepts: the training-batch concept accuracy per class along
training, read from each finished cell's ``metrics.jsonl`` (issue 49's "concept learning" figure).

Training batches are small and logged often, so a cell's records are averaged within ``BINS`` equal windows
of its task's steps before seeds are compared: a window's value per seed is the mean of that cell's logged
``concept_acc/CLASS`` within it, and the ``mean`` curve is the mean over classes. Cells at the learning
fraction only (the learning-efficiency view's), the methods that log a concept accuracy only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from conceptact.experiments.sweep.results_table import OK
from conceptact.run_layout import CONFIG_FILE, METRICS_FILE
from conceptact.training.logger import read_metrics

BINS = 20
MEAN = "mean"  # the curve of the mean over classes, beside one per class
PREFIX = "concept_acc/"


def concept_learning(
    sweep_dir: Path, rows: list[dict], tasks: list[str], methods: list[str], fractions: dict[str, float]
) -> tuple[dict, list[dict]]:
    """``({task: {"chance": c, "methods": {method: {curve: {step: [per seed]}}}}}, excluded)``; steps are the
    windows' ends as strings (JSON keys), curves ``mean`` and one per class.
    """
    cells = {
        r["cell"]: r
        for r in rows
        if r["status"] == OK and r["task"] in tasks and r["fraction"] == fractions.get(r["task"])
    }
    out: dict[str, dict] = {}
    excluded = []
    for task in tasks:
        task_cells = {c: r for c, r in cells.items() if r["task"] == task}
        records, chance = {}, None
        for cell, row in task_cells.items():
            run = sweep_dir / "runs" / cell
            try:
                logged = read_metrics(run)
            except (OSError, ValueError) as e:
                if row["policy"] in _concept_policies():
                    why = f"{METRICS_FILE} unreadable: {type(e).__name__}: {e}"
                    excluded.append(
                        {"view": "concept_learning", "task": task, "method": row["method"], "cell": cell, "reason": why}
                    )
                continue
            train = [r for r in logged if r.get("split") == "train" and any(k.startswith(PREFIX) for k in r)]
            if train:
                records[cell] = (row, train)
                chance = chance if chance is not None else _chance(run)
        if not records:
            continue
        last = max(r["step"] for _, train in records.values() for r in train)
        width = max(1, math.ceil(last / BINS))
        by_method: dict[str, dict] = {}
        for row, train in records.values():
            curves = by_method.setdefault(row["method"], {})
            for curve, by_end in accuracy_windows(train, width).items():
                for end, value in by_end.items():
                    curves.setdefault(curve, {}).setdefault(end, []).append(value)
        out[task] = {"chance": chance, "methods": {m: by_method[m] for m in methods if m in by_method}}
    return out, excluded


def accuracy_windows(records: list[dict], width: int) -> dict[str, dict[str, float]]:
    """One run's training-batch concept accuracy in windows of ``width`` steps, from its metrics.jsonl records:
    ``{class and "mean": {window end: the mean of the class's logged values in the window}}``, the ends as
    strings (JSON keys). Validation records and records without a concept accuracy are left out.
    """
    windows: dict[int, list[dict]] = {}
    for r in records:
        if r.get("split") == "train" and any(k.startswith(PREFIX) for k in r):
            windows.setdefault(max(1, math.ceil(r["step"] / width)) * width, []).append(r)
    out: dict[str, dict[str, float]] = {}
    for end, group in sorted(windows.items()):
        classes = sorted({k[len(PREFIX) :] for r in group for k in r if k.startswith(PREFIX)})
        means = {c: _mean([r[PREFIX + c] for r in group if r.get(PREFIX + c) is not None]) for c in classes}
        means = {c: v for c, v in means.items() if v is not None}
        if means:
            means[MEAN] = sum(means.values()) / len(means)
        for curve, value in means.items():
            out.setdefault(curve, {})[str(end)] = value
    return out


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _chance(run: Path) -> float | None:
    """The mean over classes of 1 / (number of values), from the run's concept schema; None if unreadable."""
    try:
        schema = json.loads((run / CONFIG_FILE).read_text())["policy"]["concept_schema"]
        sizes = [len(c["values"]) for c in (schema["classes"] if isinstance(schema, dict) else schema)]
        return sum(1.0 / n for n in sizes) / len(sizes)
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
        return None


def _concept_policies() -> tuple[str, ...]:
    from conceptact.policies.registry import CONCEPT_METHODS  # imports torch: only when a file is missing

    return CONCEPT_METHODS
