"""``conceptact report DIR``: a sweep's results as the paper's tables, a JSON summary and plots.

One module per concern: ``views`` (the score arrays each view compares), ``estimates`` (the statistics),
``scores`` (means and curves), the tables (``poi_tables``, ``aggregate_tables``, ``paper_tables``,
``object_tables``, with ``format`` and ``markdown`` assembling them), ``evals`` (what each cell's
``eval.json`` adds), ``paper_results`` (the paper's figures), ``plots``, and ``build`` (``write_report``).
"""

from conceptact.experiments.report.build import REPORT_DIR, write_report
from conceptact.experiments.report.markdown import render_markdown
from conceptact.experiments.report.poi_tables import poi_markdown

__all__ = ["REPORT_DIR", "poi_markdown", "render_markdown", "write_report"]
