"""What ``conceptact report`` reads from each finished cell's final ``eval.json`` (held-out configurations):
the concept accuracy at the episode's first query, and the per-object results (where each held-out object
type went, how each stack position came out). Only cells whose table rows say they finished are read; a
missing or unreadable file is listed, never guessed.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from conceptact.experiments.sweep.results_table import OK
from conceptact.run_layout import EVAL_FILE


def first_query_accuracy(result: dict) -> dict[str, float] | None:
    """An eval.json's concept accuracy at the episode's first query, or None when the file only has the last
    query's (older files: read after the object left its location, so it says nothing about the concepts).
    """
    if result.get("concept_accuracy_at") != "first_query":
        return None
    return result.get("concept_accuracy") or {}


@dataclass(frozen=True)
class CellEval:
    """One finished cell's final eval.json: its parsed contents, or why there are none."""

    cell: str
    task: str
    method: str
    policy: str | None
    path: Path
    result: dict | None  # None: missing or unreadable (``reason`` says which)
    reason: str = ""

    def skipped(self, view: str, reason: str | None = None) -> dict:
        """The cell as an ``excluded`` entry of ``view``."""
        return {
            "view": view,
            "task": self.task,
            "method": self.method,
            "cell": self.cell,
            "reason": reason or self.reason,
        }


def final_evals(sweep_dir: Path, rows: list[dict]) -> list[CellEval]:
    """Every finished cell's final eval.json, each file read once for every view that uses it."""
    finished = {r["cell"]: (r["task"], r["method"], r["policy"]) for r in rows if r["status"] == OK}
    out = []
    for cell, (task, method, policy) in finished.items():
        path = sweep_dir / "runs" / cell / EVAL_FILE
        try:
            result = json.loads(path.read_text())
            if not isinstance(result, dict):
                raise ValueError("not a JSON object")
        except FileNotFoundError:
            out.append(CellEval(cell, task, method, policy, path, None, f"no {path}"))
            continue
        except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as err:
            out.append(CellEval(cell, task, method, policy, path, None, f"{path} unreadable ({err})"))
            continue
        if result.get("interventions"):  # `conceptact eval --intervene --out` over a cell's own file
            forced = ", ".join(f"{k}={v}" for k, v in result["interventions"].items())
            out.append(
                CellEval(cell, task, method, policy, path, None, f"{path} is an intervened evaluation ({forced})")
            )
            continue
        out.append(CellEval(cell, task, method, policy, path, result))
    return out


def concept_accuracy(evals: list[CellEval], tasks: list[str], methods: Mapping[str, object]) -> tuple[dict, list[dict]]:
    """``{task: {method: {class: {mean, cells}}}}`` from each finished cell's final eval.json (held-out
    configurations, at the episode's first query), averaged over seeds and fractions; and the cells skipped,
    with why. Only cells of a policy that predicts concepts are read: a plain-ACT cell has none to miss.
    """
    from conceptact.policies import CONCEPT_METHODS  # torch: only when a report is made

    values: dict[tuple[str, str], dict[str, list[float]]] = {}
    skipped = []
    for e in evals:
        if e.policy not in CONCEPT_METHODS:
            continue
        if e.result is None:
            skipped.append(e.skipped("concept_accuracy"))
            continue
        accuracy = first_query_accuracy(e.result)
        if accuracy is None:
            why = f"{e.path} holds the last query's accuracy only (written before the first query was recorded)"
            skipped.append(e.skipped("concept_accuracy", why))
            continue
        for name, value in accuracy.items():
            if value is not None:
                values.setdefault((e.task, e.method), {}).setdefault(name, []).append(float(value))
    out = {}
    for task in tasks:
        for method in methods:
            for name, v in values.get((task, method), {}).items():
                entry = {"mean": float(np.mean(v)), "cells": len(v)}
                out.setdefault(task, {}).setdefault(method, {})[name] = entry
    return out, skipped


ALL_HELD_OUT = "all held-out"  # the pooled row's name in report.md
_RATES = ("grasp_rate", "success_rate", "mean_score", "placed_rate")


def per_object_results(
    evals: list[CellEval], tasks: list[str], methods: Mapping[str, object]
) -> tuple[dict, dict, list[dict]]:
    """``{task: {method: {object type: row}}}``: each finished cell's final held-out ``per_object`` table,
    pooled over seeds and fractions (rates weighted by episodes; sorting's ``areas`` and ordering's
    ``position_rates`` pooled the same way; ``cells`` counts the cells); ``{task: {method: row}}``: the same
    over every held-out object type at once (no ``areas``: each type has its own right area, so the counts
    would mix answers); and the cells whose eval.json has no per-object table (written before it existed),
    listed as skipped.
    """
    from conceptact.evaluation.results import areas_in_order  # (the evaluation package loads the simulator)

    pooled: dict[tuple[str, str], dict[str, dict]] = {}  # (task, method) -> object type -> sums
    everything: dict[tuple[str, str], dict] = {}  # (task, method) -> sums over the held-out types
    skipped = []
    for e in evals:
        table = e.result.get("per_object") if e.result is not None else None
        if not table:
            why = None if e.result is None else f"{e.path} has no per-object table (written before it existed)"
            skipped.append(e.skipped("per_object", why))
            continue
        held_out = [r for r in table.values() if r.get("held_out", False)]
        if held_out:
            total = everything.setdefault((e.task, e.method), _sums(True))
            total["cells"] += 1
            for r in held_out:
                _add(total, r)
        for name, r in table.items():
            acc = pooled.setdefault((e.task, e.method), {}).setdefault(name, _sums(r.get("held_out", False)))
            acc["cells"] += 1
            _add(acc, r)
    out: dict = {}
    out_all: dict = {}
    for task in tasks:
        for method in methods:
            for name, acc in pooled.get((task, method), {}).items():
                row = _row(acc)
                if acc["areas"]:
                    row["areas"] = areas_in_order(acc["areas"])
                out.setdefault(task, {}).setdefault(method, {})[name] = row
            if (task, method) in everything:
                out_all.setdefault(task, {})[method] = _row(everything[(task, method)])
    return out, out_all, skipped


def _sums(held_out: bool) -> dict:
    return {"held_out": held_out, "cells": 0, "episodes": 0, "sums": {}, "areas": {}, "positions": {}}


def _add(acc: dict, r: dict) -> None:
    """One cell's row for one object type into ``acc``: rates as episode-weighted sums, areas as counts."""
    n = int(r["episodes"])
    acc["episodes"] += n
    for key in _RATES:
        if r.get(key) is not None:
            acc["sums"][key] = acc["sums"].get(key, 0.0) + n * float(r[key])
    for area, count in (r.get("areas") or {}).items():
        acc["areas"][area] = acc["areas"].get(area, 0) + int(count)
    for position, rate in (r.get("position_rates") or {}).items():
        acc["positions"][position] = acc["positions"].get(position, 0.0) + n * rate


def _row(acc: dict) -> dict:
    """The pooled rates; ``areas`` are left to the caller (a per-type row has them, the all-held-out row not)."""
    n = acc["episodes"]
    row = {"held_out": acc["held_out"], "cells": acc["cells"], "episodes": n}
    row.update({key: total / n for key, total in acc["sums"].items()})
    if acc["positions"]:
        row["position_rates"] = {k: v / n for k, v in acc["positions"].items()}
    return row
