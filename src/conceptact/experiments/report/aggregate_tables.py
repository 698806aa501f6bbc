"""The aggregate tables: optimality gap, IQM and mean per method, and how many strata and seeds they rest on."""

from __future__ import annotations

from conceptact.experiments.report.estimates import METRICS
from conceptact.experiments.report.format import _estimate, _header, _keys, _label, _row


def _learning_table(report: dict) -> str:
    keys, total = _keys(report), _keys(report)[-1]
    header = ["Method", *(f"OG {_label(k)}" for k in keys), f"IQM {_label(total)}", f"Mean {_label(total)}"]
    lines = _header(header)
    for m in (m["name"] for m in report["methods"]):
        cells = [_estimate(report["optimality_gap"].get(k, {}).get(m)) for k in keys]
        cells += [_estimate(report[name].get(total, {}).get(m)) for name in ("iqm", "mean")]
        lines.append(_row([m, *cells]))
    return "\n".join(lines)


def _aggregate_table(report: dict) -> str:
    lines = _header(["Task", "Method", "Optimality gap", "IQM", "Mean"])
    sample = report["sample_efficiency"]
    for key in _keys(report):
        for m in (m["name"] for m in report["methods"]):
            if m in sample["optimality_gap"].get(key, {}):
                lines.append(_row([_label(key), m, *(_estimate(sample[n][key][m]) for n in METRICS)]))
    return "\n".join(lines)


def _strata_counts(report: dict) -> str:
    views = report["strata"]
    return "; ".join(
        f"{view.replace('_', ' ')}: " + ", ".join(f"{_label(k)} {v['count']}" for k, v in views[view].items())
        for view in ("sample_efficiency", "learning_efficiency", "final")
    )


def _learning_fraction_note(report: dict) -> str:
    fractions = report["strata"]["learning_fraction"]
    return ", ".join(f"{t} {f}" + ("" if f == 1.0 else " (1.0 not swept: the largest)") for t, f in fractions.items())


# --- markdown ----------------------------------------------------------------------------------------------
_METRIC_LABELS = {"iqm": "IQM", "mean": "Mean", "optimality_gap": "Optimality gap"}
