"""What a saved sweep must match: the protocol a sweep directory keeps in ``sweep.json``.

A directory keeps the protocol it started with (everything that decides how a cell trains and is scored);
its grid (tasks, methods, fractions, seeds) may grow. The driver, ``--status``, ``--export`` and
``--restart-task`` all ask this module whether two sweeps' dicts may stand side by side.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from conceptact.atomic import atomic_write_bytes
from conceptact.experiments.sweep.config import GRID_FIELDS, SweepConfig

SWEEP_FILE = "sweep.json"


def protocol(sweep: dict[str, Any]) -> dict[str, Any]:
    """Of a sweep's dict: everything that decides how a cell trains and is scored (all but grid and name)."""
    return {k: v for k, v in sweep.items() if k not in (*GRID_FIELDS, "name")}


def sorting_rule(sweep: dict[str, Any]) -> str:
    """The sorting rule a saved sweep.json ran under; files from before it was recorded ran under the default
    of their day, ``formula``.
    """
    from conceptact.sim.sorting import LEGACY_RULE

    return (sweep.get("eval") or {}).get("rule") or LEGACY_RULE


def as_saved(sweep: SweepConfig) -> dict:
    """The sweep as its ``sweep.json`` holds it (tuples as lists): comparable with a saved one."""
    return json.loads(json.dumps(sweep.to_dict()))


def saved_sweep(path: Path) -> dict | None:
    """A directory's sweep.json as a dict (None when it has none); unreadable JSON is an error naming it."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from err


def record_sweep(sweep: SweepConfig, out: Path) -> None:
    """Write ``sweep.json``; a directory started with another protocol is refused, naming what differs."""
    path = out / SWEEP_FILE
    current = as_saved(sweep)
    saved = saved_sweep(path)
    if saved is not None:
        conflict = protocol_conflict(saved, current, out)
        if conflict:
            raise ValueError(conflict)
        current = union_grid(saved, current)  # a grown grid (more seeds, methods) is the same study
    atomic_write_bytes(path, json.dumps(current, indent=2).encode())


def protocol_conflict(saved: dict, current: dict, out: Path) -> str | None:
    """Why ``current`` (a sweep's dict) may not continue the directory ``out`` whose sweep.json is ``saved``;
    None when it may.
    """
    path = out / SWEEP_FILE
    if sorting_rule(saved) != sorting_rule(current):
        return (
            f"{out} holds a sweep run under the sorting rule {sorting_rule(saved)!r} ({path}); this sweep "
            f"asks for {sorting_rule(current)!r}: its cells would mix two rules. Choose another --out, or "
            f"set [eval] rule = {sorting_rule(saved)!r} to continue that study"
        )
    differ = differing_settings(saved, current)
    if not differ:
        return None
    restart = ""
    if differ == ["per_task"]:  # one task's own entry: that task alone can begin again
        entries = saved.get("per_task") or {}, current.get("per_task") or {}
        tasks = [t for t in saved.get("tasks", []) if entries[0].get(t, {}) != entries[1].get(t, {})]
        restart = "".join(f", or begin {t} again with --restart-task {t} (the other tasks' cells kept)" for t in tasks)
    return (
        f"{out} holds a sweep run with other settings ({', '.join(differ)} differ from {path}); "
        f"its results would not be comparable: choose another --out, or restore the sweep file{restart}"
    )


def differing_settings(saved: dict, current: dict) -> list[str]:
    """The protocol's keys (sorting rule included) on which two sweeps' dicts differ: empty when the cells of
    one may stand beside the other's. A grid that grew is the same study; a task's [per_task] entry counts
    only for the tasks ``saved`` has run.
    """
    saved = {**saved, "eval": {**(saved.get("eval") or {}), "rule": sorting_rule(saved)}}  # legacy: explicit
    current = {**current, "eval": {**(current.get("eval") or {}), "rule": sorting_rule(current)}}
    ran = set(saved.get("tasks", []))
    now = {**protocol(current), "per_task": {t: v for t, v in current.get("per_task", {}).items() if t in ran}}
    before = protocol(saved)
    before["per_task"] = {t: v for t, v in (saved.get("per_task") or {}).items() if t in ran}
    return sorted(k for k in set(now) | set(before) if now.get(k) != before.get(k))


def union_grid(saved: dict, current: dict) -> dict:
    merged = dict(current)
    merged["per_task"] = {**(saved.get("per_task") or {}), **current.get("per_task", {})}
    for name in GRID_FIELDS:
        keep = list(saved.get(name, []))
        for item in current[name]:
            if item not in keep:
                keep.append(item)
        merged[name] = keep
    return merged
