"""``report.md``: the sections in order, each table from its own module."""

from __future__ import annotations

from pathlib import Path

from conceptact.experiments.report.aggregate_tables import (
    _aggregate_table,
    _learning_fraction_note,
    _learning_table,
    _strata_counts,
)
from conceptact.experiments.report.format import _excluded_lines
from conceptact.experiments.report.object_tables import (
    _cell_table,
    _concept_table,
    _cost_table,
    _mean_table,
    _object_table,
)
from conceptact.experiments.report.paper_tables import _paper_tables
from conceptact.experiments.report.poi_tables import _per_step_markdown, poi_markdown
from conceptact.experiments.report.views import STRATUM_DEFINITION


def render_markdown(report: dict, sweep_dir: Path) -> str:
    """report.md: a header saying what was aggregated, then the tables."""
    s, cells = report["settings"], report["cells"]
    lines = [
        f"# Sweep report: {sweep_dir}",
        "",
        f"- Cells: {cells['finished']} finished, {cells['failed']} failed; seeds {cells['seeds']}.",
        f"- Strata: {STRATUM_DEFINITION}",
        f"- Strata per view: {_strata_counts(report)}.",
        f"- Learning-efficiency fraction per task: {_learning_fraction_note(report)}.",
        f"- Intervals: {s['confidence']:.0%} percentile intervals over {s['reps']} stratified bootstrap resamples "
        f"(numpy default_rng seed {s['seed']}).",
        "",
        "## Probability of improvement (sample efficiency)",
        "",
        poi_markdown(report),
        "",
        "## Probability of improvement at the last evaluation (strata: the fractions at the task's last step)",
        "",
        poi_markdown(report, "probability_of_improvement_final"),
        "",
        "## Probability of improvement at each evaluation (strata: the fractions at that step)",
        "",
        _per_step_markdown(report),
        "",
        "## Optimality gap (learning efficiency; lower is better)",
        "",
        _learning_table(report),
        "",
        "## Beside the paper",
        "",
        _paper_tables(report),
        "",
        "## Aggregate metrics (sample efficiency)",
        "",
        _aggregate_table(report),
        "",
        "## Concept-prediction accuracy (held-out configurations, final evaluation, first query)",
        "",
        _concept_table(report),
        "",
        "## Held-out results per object type (final evaluation, pooled over seeds and fractions)",
        "",
        _object_table(report),
    ]
    lines += ["", "## Mean held-out score at each evaluation (over seeds, per data fraction)", ""]
    lines += [_mean_table(report)]
    lines += ["", "## Cost (finished cells, as measured)", "", _cost_table(report)]
    lines += ["", "## Every finished cell (normalised held-out score at each evaluation)", "", _cell_table(report)]
    if report["excluded"]:
        lines += ["", "## Excluded", ""] + _excluded_lines(report["excluded"])
    if report["failed_cells"]:
        lines += ["", "## Failed cells", ""] + [f"- `{c['cell']}`: {c['error']}" for c in report["failed_cells"]]
    lines += ["", "## Plots", ""] + [f"![{name}]({name})" for name in report["plots"]]
    return "\n".join(lines) + "\n"
