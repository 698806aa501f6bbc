"""Beside the paper: each of the paper's figures next to the study's, with a verdict per cell."""

from __future__ import annotations

from conceptact.experiments.report.format import _estimate, _header, _keys, _label, _row


def _paper_tables(report: dict) -> str:
    """Each PoI pair and optimality gap the paper reports, this study's estimate next to the paper's."""
    paper = report["paper"]
    if not paper["probability_of_improvement"] and not paper["optimality_gap"]:
        return "No method of this sweep is one the paper's tables report."
    lines = [
        "The paper's figures are from its tables (a real SO-100 arm; its own steps, fractions and seeds). A "
        "probability of improvement *agrees* when both intervals say the same: above 0.5 (better), below "
        "(worse), or across it (unclear).",
    ]
    if paper["probability_of_improvement"]:
        lines += [
            "",
            *_header(["Pair", "The paper's pair", "Task", "This study", "Paper", "This study says", "Paper says"]),
        ]
    for entry in paper["probability_of_improvement"]:
        for key in _keys(report):
            if key in entry:
                e = entry[key]
                says = e["ours_says"] or "—"
                if e["agrees"] is not None:
                    says += " (agrees)" if e["agrees"] else " (differs)"
                cells = [_estimate(e["ours"], poi=True), _estimate(e["paper"], poi=True), says, e["paper_says"]]
                lines.append(_row([entry["pair"], entry["paper_pair"], _label(key), *cells]))
    if paper["optimality_gap"]:
        lines += ["", *_header(["Method", "The paper's method", "Task", "OG this study", "OG paper"])]
        for e in paper["optimality_gap"]:
            cells = [e["method"], e["paper_method"], _label(e["task"]), _estimate(e["ours"]), _estimate(e["paper"])]
            lines.append(_row(cells))
    return "\n".join(lines)
