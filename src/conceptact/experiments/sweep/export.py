"""``conceptact sweep FILE --out DIR --export DEST``: a sweep's finished cells without their weights, in a
directory small enough to commit beside the code or to send to a colleague.

DEST is itself a sweep directory: ``conceptact report DEST`` reads it, and a sweep run on a copy of it skips
its finished cells. It receives DIR's ``sweep.json``, the results table's rows of finished cells, and each
finished cell's ``config.json``, ``eval.json``, ``metrics.jsonl`` and ``evals/step_N.json`` (checkpoints,
TensorBoard logs and the demonstrations stay behind: a finished cell is never resumed, and the
demonstrations are collected again, deterministically). Exporting again into the same DEST as the study goes
on adds the newly finished cells; cells DEST holds that DIR lacks are kept. DEST may hold other files (a
README); those are not touched. A DEST that holds another study's export is refused.

Every file is written atomically, and the results table last: an export cut short leaves DEST's previous
table, and the cells it lists, intact.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from conceptact.atomic import atomic_write_bytes
from conceptact.experiments.sweep.lock import holding
from conceptact.experiments.sweep.protocol import SWEEP_FILE, differing_settings, saved_sweep, sorting_rule, union_grid
from conceptact.experiments.sweep.results_table import OK, RESULTS_FILE, ResultsTable
from conceptact.run_layout import CONFIG_FILE, EVAL_FILE, EVALS_DIR, MACHINES_FILE, METRICS_FILE, eval_paths

CELL_FILES = (CONFIG_FILE, EVAL_FILE, METRICS_FILE)  # and every periodic evaluation
OPTIONAL_CELL_FILES = (MACHINES_FILE,)  # where it trained; older runs lack it


@dataclass
class ExportSummary:
    cells: int  # finished cells DEST holds now
    new: int  # of them, exported for the first time
    updated: int  # exported before, with a file that changed since
    unchanged: int
    kept: int  # in DEST only (DIR no longer has them): left as they were


def export_sweep(out: str | Path, dest: str | Path) -> ExportSummary:
    out, dest = Path(out), Path(dest)
    if dest.resolve() == out.resolve():
        raise ValueError(f"--export {dest}: that is the sweep directory itself; export into another directory")
    study = saved_sweep(out / SWEEP_FILE)
    if study is None:
        raise FileNotFoundError(f"{out / SWEEP_FILE}: not found; {out} is not a sweep directory (nothing to export)")
    rows = [r for r in ResultsTable(out).rows() if r["status"] == OK]
    cells = sorted({r["cell"] for r in rows})
    sources = {cell: _cell_files(out, cell) for cell in cells}  # every file checked before anything is written
    with holding(dest, f"an export from {out}"):  # a sweep running in dest would write beside it
        earlier = saved_sweep(dest / SWEEP_FILE)
        if earlier is not None:
            _refuse_another_study(earlier, study, out, dest)
            study = union_grid(earlier, study)
        exported = [r for r in ResultsTable(dest).rows() if r["status"] == OK]
        before = {r["cell"] for r in exported}
        kept_rows = [r for r in exported if r["cell"] not in sources]

        new = updated = unchanged = 0
        for cell, files in sources.items():
            changed = _copy_cell(files, dest / "runs" / cell)
            if cell not in before:
                new += 1
            elif changed:
                updated += 1
            else:
                unchanged += 1
        atomic_write_bytes(dest / SWEEP_FILE, json.dumps(study, indent=2).encode())
        ResultsTable(dest).write(kept_rows + rows)
        kept = len({r["cell"] for r in kept_rows})
    return ExportSummary(cells=len(cells) + kept, new=new, updated=updated, unchanged=unchanged, kept=kept)


def _refuse_another_study(earlier: dict, study: dict, out: Path, dest: Path) -> None:
    if sorting_rule(earlier) != sorting_rule(study):
        what = f"the sorting rule is {sorting_rule(earlier)!r} there and {sorting_rule(study)!r} in {out}"
    else:
        differ = differing_settings(earlier, study)
        if not differ:
            return
        what = f"{', '.join(differ)} differ from {out / SWEEP_FILE}"
    raise ValueError(
        f"--export {dest}: it holds an export of another study ({dest / SWEEP_FILE}: {what}); their cells "
        "would not be comparable: export into another directory"
    )


def _cell_files(out: Path, cell: str) -> dict[str, Path]:
    """``{path inside the cell's run directory: source}``; a finished cell missing one is an error naming it."""
    run = out / "runs" / cell
    files = {name: run / name for name in CELL_FILES}
    files.update({name: run / name for name in OPTIONAL_CELL_FILES if (run / name).is_file()})
    files.update({f"{EVALS_DIR}/{p.name}": p for _, p in eval_paths(run)})
    missing = [str(p) for p in files.values() if not p.is_file()]
    if not any(name.startswith(f"{EVALS_DIR}/") for name in files):
        missing.append(str(run / EVALS_DIR / "step_*.json"))
    if missing:
        raise FileNotFoundError(
            f"{out / RESULTS_FILE} lists {cell} as finished, but its run lacks {', '.join(missing)}: its run "
            "directory was moved or trimmed; restore it and export again"
        )
    return files


def _copy_cell(files: dict[str, Path], target: Path) -> bool:
    """Make ``target`` an exact copy of one cell's files (evaluations it no longer has are removed); whether
    anything changed.
    """
    changed = False
    for name, source in files.items():
        data, path = source.read_bytes(), target / name
        if not path.is_file() or path.read_bytes() != data:
            atomic_write_bytes(path, data)
            changed = True
    for _, stale in eval_paths(target):
        if f"{EVALS_DIR}/{stale.name}" not in files:
            stale.unlink()
            changed = True
    return changed
