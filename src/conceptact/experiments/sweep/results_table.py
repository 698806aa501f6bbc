"""A sweep's results table (``DIR/results.parquet``): one row per evaluation of a cell, one per failed cell.

Only the sweep's driver process writes it, a whole cell at a time, by rewriting the file through a temp
file and ``os.replace``: a crash leaves the previous complete table, never a half-written row. Each cell's
run directory also keeps its evaluations (``evals/step_*.json``), so a lost table is rebuilt by rerunning
the sweep without retraining anything.

Columns (``SCHEMA``):

- ``cell`` ``task/method/f<fraction>/s<seed>``; ``task``, ``method`` (the sweep's method name, e.g.
  ``lav-act-generic``), ``policy`` (the policy type it trains), ``fraction``, ``seed``;
- ``status``: ``ok`` (an evaluation) or ``failed`` (the cell raised: ``error`` holds why; no scores);
- ``step``, ``train_time_s`` (training seconds by that step), ``eval_wall_time_s``;
- ``scores`` (per-episode raw scores), ``max_score`` (3 sorting, 6 ordering), ``normalized_score`` (mean of
  score / max_score), ``success_rate``;
- ``val_loss`` / ``val_l1``: the hold-out loss logged at that step (null without a hold-out);
- ``concept_accuracy``: mean over concept classes of the first query's argmax accuracy (null for ACT, and for
  evaluations written before the first query was recorded);
- ``recorded_at``: ISO time the row was written.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from conceptact.atomic import atomic_write_bytes

RESULTS_FILE = "results.parquet"
OK, FAILED = "ok", "failed"

SCHEMA = pa.schema(
    [
        ("cell", pa.string()),
        ("task", pa.string()),
        ("method", pa.string()),
        ("policy", pa.string()),
        ("fraction", pa.float64()),
        ("seed", pa.int64()),
        ("status", pa.string()),
        ("step", pa.int64()),
        ("train_time_s", pa.float64()),
        ("eval_wall_time_s", pa.float64()),
        ("scores", pa.list_(pa.int64())),
        ("max_score", pa.int64()),
        ("normalized_score", pa.float64()),
        ("success_rate", pa.float64()),
        ("val_loss", pa.float64()),
        ("val_l1", pa.float64()),
        ("concept_accuracy", pa.float64()),
        ("error", pa.string()),
        ("recorded_at", pa.string()),
    ]
)


class ResultsTableError(ValueError):
    """The results table is unreadable or lacks what a sweep writes: names the file and what is wrong."""


class ResultsTable:
    def __init__(self, path: str | Path):
        path = Path(path)  # the sweep directory (it need not exist yet), or the .parquet file itself
        self.path = path if path.suffix == ".parquet" else path / RESULTS_FILE

    def exists(self) -> bool:
        return self.path.is_file()

    def read(self) -> pa.Table:
        """The whole table, checked against ``SCHEMA`` (an absent file is an empty table)."""
        if not self.path.is_file():
            return SCHEMA.empty_table()
        try:
            table = pq.read_table(self.path)
        except (pa.ArrowException, OSError) as err:
            raise ResultsTableError(
                f"{self.path}: not a readable parquet file ({err}). It may be corrupt or partly copied: move it "
                "aside and rerun the sweep, which rebuilds it from the finished cells' runs/ without retraining"
            ) from err
        missing = [f.name for f in SCHEMA if f.name not in table.column_names]
        if missing:
            raise ResultsTableError(
                f"{self.path}: missing column(s) {missing}; a sweep's results table has {SCHEMA.names}"
            )
        wrong = [
            f"{f.name} ({table.schema.field(f.name).type}, expected {f.type})"
            for f in SCHEMA
            if not table.schema.field(f.name).type.equals(f.type)
        ]
        if wrong:
            raise ResultsTableError(f"{self.path}: column type(s) differ from a sweep's: {', '.join(wrong)}")
        statuses = set(table.column("status").to_pylist()) - {OK, FAILED}
        if statuses:
            raise ResultsTableError(f"{self.path}: unknown status value(s) {sorted(statuses)}; expected ok or failed")
        return table.select(SCHEMA.names)

    def rows(self) -> list[dict]:
        return self.read().to_pylist()

    def cells(self, status: str = OK) -> set[str]:
        return {r["cell"] for r in self.rows() if r["status"] == status}

    def replace_cell(self, cell: str, rows: Iterable[dict]) -> None:
        """Drop whatever the table holds for ``cell`` (e.g. an earlier failure), then add ``rows``, atomically."""
        stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
        new = [{**{name: None for name in SCHEMA.names}, **r, "cell": cell, "recorded_at": stamp} for r in rows]
        kept = [r for r in self.rows() if r["cell"] != cell]
        self.write(kept + new, what=f"rows for {cell}")

    def write(self, rows: list[dict], what: str = "rows") -> None:
        """Replace the whole table with ``rows`` (each with every column), atomically."""
        try:
            table = pa.Table.from_pylist(rows, schema=SCHEMA)
        except (pa.ArrowInvalid, pa.ArrowTypeError) as err:
            raise ResultsTableError(f"{self.path}: {what} do not fit the results schema ({err})") from err
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        atomic_write_bytes(self.path, buffer.getvalue())
