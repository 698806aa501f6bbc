"""Atomic file writes, shared by datasets, checkpoints and reports: nothing half-written is ever visible."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def temp_file_beside(path: Path) -> tuple[int, str]:
    """``(fd, name)`` of a new hidden temp file in ``path``'s directory, to be renamed onto ``path``.

    ``mkstemp`` makes it 0600; it gets the mode an ordinary new file would (0666 less the umask), so what a
    user writes (datasets, checkpoints, reports) can be shared with a team without a ``chmod``.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, shared_mode(0o666))
    return fd, tmp


def temp_dir_beside(path: Path) -> Path:
    """A new hidden temp directory beside ``path`` (to be renamed onto it), with an ordinary directory's mode."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    tmp.chmod(shared_mode(0o777))
    return tmp


def shared_mode(mode: int) -> int:
    umask = os.umask(0)  # the only way to read it; set back at once
    os.umask(umask)
    return mode & ~umask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write via a temp file in the same directory + fsync + ``os.replace`` (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = temp_file_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
