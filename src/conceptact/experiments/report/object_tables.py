"""The per-object and per-evaluation tables: concept accuracy, held-out objects, mean scores, cost, every cell."""

from __future__ import annotations

from conceptact.experiments.report.evals import ALL_HELD_OUT
from conceptact.experiments.report.format import _header, _label, _row


def _concept_table(report: dict) -> str:
    accuracy = report["concept_accuracy"]
    if not accuracy:
        return "No cell's eval.json has concept accuracies at the first query."
    lines = _header(["Task", "Method", "Concept class", "Accuracy", "Cells"])
    for task, by_method in accuracy.items():
        for method, by_class in by_method.items():
            for name, e in by_class.items():
                lines.append(_row([task, method, name, f"{e['mean']:.2f}", str(e["cells"])]))
    return "\n".join(lines)


def _object_table(report: dict) -> str:
    """Per task, method and held-out object type: grasped, sorted right, and where it went (sorting: the area
    it ended in; ordering: each stack position right, and the first pick); after a method's types, where it has
    more than one, the same over all of them at once.
    """
    objects = report.get("per_object") or {}
    if not objects:
        return "No cell's eval.json has a per-object table."
    lines = _header(["Task", "Method", "Object", "Episodes", "Grasp", "Correct", "Where it went"])
    for task, by_method in objects.items():
        for method, rows in by_method.items():
            for name, r in rows.items():
                if not r["held_out"]:
                    continue
                lines.append(_object_row(task, method, name, r))
            pooled = (report.get("per_object_pooled") or {}).get(task, {}).get(method)
            if pooled and sum(r["held_out"] for r in rows.values()) > 1:
                lines.append(_object_row(task, method, f"*{ALL_HELD_OUT}*", pooled))
    return "\n".join(lines)


def _object_row(task: str, method: str, name: str, r: dict) -> str:
    where = ", ".join(f"{a}: {n}" for a, n in (r.get("areas") or {}).items())
    where = where or ", ".join(f"{k} {v:.0%}" for k, v in (r.get("position_rates") or {}).items())
    grasp, success = r.get("grasp_rate"), r.get("success_rate")
    grasp, success = (f"{x:.0%}" if x is not None else "—" for x in (grasp, success))
    return _row([task, method, name, str(r["episodes"]), grasp, success, where or "-"])


def _mean_table(report: dict) -> str:
    """Per task, a row per method and fraction: the mean score at each step, the success rate at the last."""
    parts = []
    for task, t in (report.get("mean_scores") or {}).items():
        if not t["rows"]:
            continue
        last = t["steps"][-1]
        lines = [f"{_label(task)}:", ""]
        lines += _header(["Method", "Fraction", "Seeds", *(f"step {s}" for s in t["steps"]), f"Success at {last}"])
        for r in t["rows"]:
            seeds = sorted(set(r["seeds"]))
            seeds = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}–{seeds[-1]}"
            cells = [f"{x:.2f}" if x is not None else "—" for x in r["score"]]
            success = f"{r['success'][-1]:.0%}" if r["success"][-1] is not None else "—"
            lines.append(_row([r["method"], f"{r['fraction']:.2f}", seeds, *cells, success]))
        parts.append("\n".join(lines))
    return "\n\n".join(parts) or "No finished evaluation."


def _cost_table(report: dict) -> str:
    """Minutes per cell and the total, per task and method: what the study cost on the machine it ran on."""
    lines = _header(["Task", "Method", "Cells", "Training per cell", "Evaluation per cell", "Cell-hours"])
    for task, by_method in report["cost"].items():
        for method, c in by_method.items():
            times = [f"{c['train_s'] / 60:.1f} min", f"{c['eval_s'] / 60:.1f} min", f"{c['cell_hours']:.2f}"]
            lines.append(_row([task, method, str(c["cells"]), *times]))
    return "\n".join(lines)


def _cell_table(report: dict) -> str:
    """Per task, a row per finished cell: its score at each evaluation step and its training time."""
    parts = []
    for t in report["per_cell"].values():
        lines = _header(["Cell", *(f"step {s}" for s in t["steps"]), "Training", "Trained on"])
        for c in t["cells"]:
            scores = [f"{x:.2f}" if x is not None else "—" for x in c["scores"]]
            train = f"{c['train_s']:.0f} s" if c["train_s"] is not None else "—"
            machines = " → ".join(c.get("trained_on") or []) or "not recorded"
            lines.append(_row([c["cell"], *scores, train, machines]))
        parts.append("\n".join(lines))
    return "\n\n".join(parts)
