"""``conceptact sweep``: a study's cells trained, evaluated and tabled, restartably.

``config`` (the sweep file), ``protocol`` (what a saved sweep must match), ``run`` (the driver), ``cell`` (one
cell's job), ``executors`` (local processes or Ray), ``results_table`` (``results.parquet``), ``status``,
``export``, ``restart``, ``lock`` (one writer at a time) and ``collection`` (the demonstrations).
"""

from conceptact.experiments.sweep.config import SweepConfig, load_sweep, shipped_sweeps
from conceptact.experiments.sweep.run import SweepSummary, run_sweep

__all__ = ["SweepConfig", "SweepSummary", "load_sweep", "run_sweep", "shipped_sweeps"]
