"""A ``flock`` on a directory itself, so that no lock file is left in what a user made.

Local filesystems lock a directory opened to read. NFS emulates ``flock`` with POSIX write locks, which
such a descriptor cannot take (``EBADF``), and some filesystems have no locks at all: there the answer is
None and the caller decides what to do unguarded (the sweep warns and goes on; a concepts file's save
warns and relies on its digest check). Any other error is raised.
"""

from __future__ import annotations

import errno

try:
    import fcntl
except ImportError:  # not POSIX: nothing can be locked (and a directory cannot be opened)
    fcntl = None

AVAILABLE = fcntl is not None
UNSUPPORTED = {errno.EBADF, errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL}


def lock(fd: int, *, shared: bool = False, wait: bool = True) -> bool | None:
    """Lock the open directory ``fd`` (released when it is closed): True once held; False if another
    process holds it and ``wait`` is False; None where the filesystem (or the platform) cannot lock it.
    """
    if fcntl is None:
        return None
    operation = (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | (0 if wait else fcntl.LOCK_NB)
    try:
        fcntl.flock(fd, operation)
    except BlockingIOError:
        return False
    except OSError as err:
        if err.errno in UNSUPPORTED:
            return None
        raise
    return True
