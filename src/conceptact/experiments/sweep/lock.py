"""One writer per sweep directory at a time.

Two drivers on one directory would train the same cells into the same run directories (each resuming the
other's checkpoints) and replace each other's rows of the results table; a ``--restart-task`` or an
``--export`` into a directory whose sweep is running would move or overwrite cells under a live worker.
Each of them holds an exclusive ``flock`` on the directory itself while it writes, and says who it is in
``DIR/.sweep.driver.json`` (pid, host, start, command) so that the one refused can be told whom to wait for.
The kernel drops the lock when its holder exits, however it exits: a killed driver leaves no stale lock,
only a stale note that nothing reads while the lock is free. ``--status`` and reports only read. Where the
filesystem cannot lock a directory (NFS, which a Ray cluster's shared sweep directory may be on), the writer
says so on stderr and goes on unguarded.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from conceptact import dirlock
from conceptact.atomic import atomic_write_bytes

DRIVER_FILE = ".sweep.driver.json"
PATIENCE_S = 2.0  # how long a writer waits out a --status probe's moment of shared lock


class SweepBusyError(ValueError):
    """Another process is writing to the sweep directory; nothing was written."""


@contextlib.contextmanager
def holding(out: str | Path, doing: str) -> Iterator[None]:
    """Hold ``out`` (created if missing) for ``doing`` (what the holder does, for the one refused)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not dirlock.AVAILABLE:  # not POSIX: nothing to hold, as for the concepts file's lock
        yield
        return
    fd = os.open(out, os.O_RDONLY)
    try:
        taken = _take(fd)
        if taken is False:
            raise SweepBusyError(
                f"{out}: {_who(out)} is writing to it; {doing} would write beside it. Wait for it to end, or "
                "stop it (SIGTERM or Ctrl-C: a sweep keeps its finished cells and its cells' checkpoints), "
                "then run this again"
            )
        if taken is None:
            print(
                f"{out}: its filesystem does not lock directories, so nothing stops a second sweep, restart or "
                "export from writing beside this one: run one at a time",
                file=sys.stderr,
            )
        note = out / DRIVER_FILE
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "doing": doing,
            "command": " ".join(sys.argv),
        }
        atomic_write_bytes(note, json.dumps(me, indent=2).encode())
        try:
            yield
        finally:
            note.unlink(missing_ok=True)
    finally:
        os.close(fd)  # releases the lock


def _take(fd: int) -> bool | None:
    """The exclusive lock (True), waiting out a ``holder`` probe (a shared lock held for a moment) but not a
    writer (False); None where the filesystem has no such lock (NFS emulates ``flock`` with write locks,
    which a directory opened to read cannot take).
    """
    deadline = time.monotonic() + PATIENCE_S
    while (taken := dirlock.lock(fd, wait=False)) is False and time.monotonic() < deadline:
        time.sleep(0.05)
    return taken


def holder(out: str | Path) -> dict | None:
    """Who holds ``out`` now (its ``.sweep.driver.json``), or None when nobody does."""
    out = Path(out)
    if not dirlock.AVAILABLE or not out.is_dir():
        return None
    fd = os.open(out, os.O_RDONLY)
    try:
        # granted only while nobody holds it exclusively; None: no lock to probe, nobody known to hold it
        if dirlock.lock(fd, shared=True, wait=False) is False:
            return _note(out) or {}
        return None
    finally:
        os.close(fd)


def _note(out: Path) -> dict | None:
    try:
        note = json.loads((out / DRIVER_FILE).read_text())
    except (OSError, ValueError):  # written just after the lock is taken: a moment may see none yet
        return None
    return note if isinstance(note, dict) else None


def _who(out: Path) -> str:
    note = _note(out)
    if not note:
        return "another process"
    return (
        f"process {note.get('pid')} on {note.get('host')} ({note.get('doing')}, since {note.get('started')}: "
        f"{note.get('command')})"
    )
