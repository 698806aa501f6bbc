"""Formatting shared by the report's tables: labels, estimates, rows, and the lines listing what was left out."""

from __future__ import annotations

from conceptact.experiments.report.paper_results import BOTH


def _keys(report: dict) -> list[str]:
    return report["tasks"] + ([BOTH] if len(report["tasks"]) > 1 else [])


TASK_LABELS = {"sorting": "Task 1 (sorting)", "ordering": "Task 2 (ordering)", BOTH: "Both"}  # the paper's columns


def _label(key: str) -> str:
    return TASK_LABELS.get(key, key)


def _estimate(e: dict | None, poi: bool = False) -> str:
    if e is None:
        return "—"
    text = f"{e['point']:.2f} [{e['ci'][0]:.2f}, {e['ci'][1]:.2f}]"
    return f"**{text}**" if poi and (e["ci"][0] > 0.5 or e["ci"][1] < 0.5) else text


def _header(names: list[str]) -> list[str]:
    return [_row(names), _row(["---"] * len(names))]


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _excluded_lines(excluded: list[dict]) -> list[str]:
    """One line per dropped seed, stratum or method; missing eval.json files counted per task and method."""
    views, no_eval = {}, {}  # the same exclusion in several views is one line naming them
    for e in excluded:
        if e["view"] in ("concept_accuracy", "per_object"):
            stale = "last query" in e["reason"] or "per-object table" in e["reason"]
            no_eval.setdefault((e["view"], e["task"], e["method"], stale), []).append(e["cell"])
            continue
        what = ", ".join(f"{k} {e[k]}" for k in ("task", "method", "seed", "stratum") if k in e)
        views.setdefault((what, e["reason"]), []).append(e["view"].replace("_", " "))
    lines = [f"- {', '.join(dict.fromkeys(v))}: {what}: {reason}" for (what, reason), v in views.items()]
    stale_why = {
        "concept_accuracy": "whose eval.json holds the last query's accuracy only (written before the first query "
        "was recorded)",
        "per_object": "whose eval.json has no per-object table (written before it existed)",
    }
    for (view, task, method, stale), cells in no_eval.items():
        why = stale_why[view] if stale else "without a readable eval.json"
        lines.append(f"- {view.replace('_', ' ')}: {task}, {method}: {len(cells)} cell(s) {why}")
    return lines
