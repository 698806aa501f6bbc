"""The probability-of-improvement tables in the paper's layout: the trajectory, the last evaluation, each step."""

from __future__ import annotations

from conceptact.experiments.report.format import _estimate, _header, _keys, _label, _row


def poi_markdown(report: dict, key: str = "probability_of_improvement") -> str:
    """The paper's layout: per method X, rows "> Y" for each Y it is compared with; a column per task and Both.
    ``key``: which view's estimates (the whole trajectory's, or the last evaluation's).
    """
    pairs = report.get("poi_pairs") or []
    if not pairs:
        return "Only one method: no probability of improvement to report."
    keys = _keys(report)
    lines = _header(["Method", "", *(_label(k) for k in keys)])
    previous = None
    for x, y in pairs:
        cells = [_estimate(report.get(key, {}).get(k, {}).get(f"{x} > {y}"), poi=True) for k in keys]
        lines.append(_row([x if x != previous else "", f"> {y}", *cells]))
        previous = x
    return "\n".join(lines + ["", "Bold: the interval excludes 0.5."])


def _per_step_markdown(report: dict) -> str:
    """Per task, a row per pair and a column per evaluation step."""
    pairs = report.get("poi_pairs") or []
    if not pairs:
        return "Only one method: no probability of improvement to report."
    parts = []
    for task, by_step in report["probability_of_improvement_per_step"].items():
        rows, previous = [], None
        for x, y in pairs:
            key = f"{x} > {y}"
            if not any(key in estimates for estimates in by_step.values()):  # a pair not compared on this task
                continue
            cells = [_estimate(estimates.get(key), poi=True) for estimates in by_step.values()]
            rows.append(_row([x if x != previous else "", f"> {y}", *cells]))
            previous = x
        if rows:
            parts.append("\n".join([f"{_label(task)}:", "", *_header(["Method", "", *by_step]), *rows]))
    if not parts:
        return "No pair of methods has scores at the same step."
    return "\n\n".join(parts + ["Bold: the interval excludes 0.5."])
