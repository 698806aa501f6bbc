"""What ``conceptact report`` reads from each finished cell's final ``eval.json`` (held-out configurations):
the concept accuracy at the episode's first query, and the per-object results (where each held-out object
type went, how each stack position came out). Only cells whose table rows say they finished are read; a
missing or unreadable file is listed, never guessed.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from conceptact.experiments.results_table import OK


def first_query_accuracy(result: dict) -> dict[str, float] | None:
    """An eval.json's concept accuracy at the episode's first query, or None when the file only has the last
    query's (older files: read after the object left its location, so it says nothing about the concepts).
    """
    if result.get("concept_accuracy_at") != "first_query":
        return None
    return result.get("concept_accuracy") or {}


def final_evals(sweep_dir: Path, rows: list[dict], view: str, policies=None):
    """(cell, task, method, eval.json dict) for each finished cell (of ``policies`` only, when given), and the
    cells whose file is missing or unreadable, as ``excluded`` entries of ``view``.
    """
    finished = {r["cell"]: (r["task"], r["method"]) for r in rows if r["status"] == OK}
    found, skipped = [], []
    for cell, (task, method) in finished.items():
        if policies is not None and next(r["policy"] for r in rows if r["cell"] == cell) not in policies:
            continue
        path = sweep_dir / "runs" / cell / "eval.json"
        try:
            result = json.loads(path.read_text())
            if not isinstance(result, dict):
                raise ValueError("not a JSON object")
        except FileNotFoundError:
            skipped.append({"view": view, "task": task, "method": method, "cell": cell, "reason": f"no {path}"})
            continue
        except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as err:
            why = f"{path} unreadable ({err})"
            skipped.append({"view": view, "task": task, "method": method, "cell": cell, "reason": why})
            continue
        found.append((cell, task, method, result))
    return found, skipped


def concept_accuracy(
    sweep_dir: Path, rows: list[dict], tasks: list[str], methods: Mapping[str, object]
) -> tuple[dict, list[dict]]:
    """``{task: {method: {class: {mean, cells}}}}`` from each finished cell's final eval.json (held-out
    configurations, at the episode's first query), averaged over seeds and fractions; and the cells skipped,
    with why. Only cells of a policy that predicts concepts are read: a plain-ACT cell has none to miss.
    """
    from conceptact.policies import CONCEPT_METHODS  # torch: only when a report is made

    values: dict[tuple[str, str], dict[str, list[float]]] = {}
    found, skipped = final_evals(sweep_dir, rows, "concept_accuracy", CONCEPT_METHODS)
    for cell, task, method, result in found:
        accuracy = first_query_accuracy(result)
        if accuracy is None:
            path = sweep_dir / "runs" / cell / "eval.json"
            why = f"{path} holds the last query's accuracy only (written before the first query was recorded)"
            skipped.append({"view": "concept_accuracy", "task": task, "method": method, "cell": cell, "reason": why})
            continue
        for name, value in accuracy.items():
            if value is not None:
                values.setdefault((task, method), {}).setdefault(name, []).append(float(value))
    out = {}
    for task in tasks:
        for method in methods:
            for name, v in values.get((task, method), {}).items():
                entry = {"mean": float(np.mean(v)), "cells": len(v)}
                out.setdefault(task, {}).setdefault(method, {})[name] = entry
    return out, skipped


def per_object_results(
    sweep_dir: Path, rows: list[dict], tasks: list[str], methods: Mapping[str, object]
) -> tuple[dict, list[dict]]:
    """``{task: {method: {object type: row}}}``: each finished cell's final held-out ``per_object`` table,
    pooled over seeds and fractions (rates weighted by episodes; sorting's ``areas`` and ordering's
    ``position_rates`` pooled the same way; ``cells`` counts the cells). Cells whose eval.json has no
    per-object table (written before it existed) are listed as skipped.
    """
    pooled: dict[tuple[str, str, str], dict] = {}
    found, skipped = final_evals(sweep_dir, rows, "per_object")
    for cell, task, method, result in found:
        table = result.get("per_object")
        if not table:
            why = f"{sweep_dir / 'runs' / cell / 'eval.json'} has no per-object table (written before it existed)"
            skipped.append({"view": "per_object", "task": task, "method": method, "cell": cell, "reason": why})
            continue
        for name, r in table.items():
            n = int(r["episodes"])
            acc = pooled.setdefault((task, method, name), {"held_out": r.get("held_out", False), "cells": 0, "n": 0})
            acc["cells"] += 1
            acc["n"] += n
            for key in ("grasp_rate", "success_rate", "mean_score", "placed_rate"):
                if r.get(key) is not None:
                    acc[key] = acc.get(key, 0.0) + n * float(r[key])
            for area, count in (r.get("areas") or {}).items():
                acc.setdefault("areas", {})[area] = acc.get("areas", {}).get(area, 0) + int(count)
            for position, rate in (r.get("position_rates") or {}).items():
                acc.setdefault("position_rates", {})[position] = (
                    acc.get("position_rates", {}).get(position, 0.0) + n * rate
                )
    out: dict = {}
    for task in tasks:
        for method in methods:
            for (t, m, name), acc in pooled.items():
                if (t, m) != (task, method):
                    continue
                n = acc.pop("n")
                row = {"held_out": acc.pop("held_out"), "cells": acc.pop("cells"), "episodes": n}
                for key, value in acc.items():
                    if key == "areas":
                        row[key] = value
                    elif key == "position_rates":
                        row[key] = {k: v / n for k, v in value.items()}
                    else:
                        row[key] = value / n
                out.setdefault(task, {}).setdefault(method, {})[name] = row
    return out, skipped
