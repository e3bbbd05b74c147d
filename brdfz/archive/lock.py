"""An exclusive advisory lock on a library, so concurrent writers never lose each other's updates.

Every write is atomic (temp file, fsync, rename), but two read-modify-write cycles that overlap
still lose one update: both read the old library, the second rename wins. Writers therefore hold
``fcntl.flock`` on a sidecar ``LIB.lock`` for the whole cycle. The lock is on the sidecar, not on
the library, because the library's inode is replaced by each rename and a lock on it would be
held on a file nobody opens any more. The holder deletes the
sidecar before it lets go, and a writer that got the lock checks that the sidecar it locked is still
the one at ``LIB.lock`` (else it locked a deleted file and tries again): no sidecar is left behind
after a clean exit, and two writers never hold locks on two different sidecars at once. A writer
killed with -9 leaves an unlocked sidecar, which the next writer simply uses.

Readers take no lock: a rename is atomic, so they see the old library or the new one, whole.
"""

from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from typing import Iterator

from ..errors import BrdfzError

DEFAULT_WAIT_SECONDS = 60.0


class LockTimeoutError(BrdfzError):
    """Another writer held the library's lock longer than the caller agreed to wait."""


def lock_path(path: str) -> str:
    return path + ".lock"


@contextmanager
def library_lock(path: str, wait: float = DEFAULT_WAIT_SECONDS) -> Iterator[None]:
    """Hold the exclusive lock of library ``path`` (waiting up to ``wait`` seconds) inside the block.

    The kernel drops the lock when the holder exits, however it exits (kill -9 included), so a
    crashed writer never leaves a library locked.
    """
    sidecar = lock_path(path)
    deadline = time.monotonic() + max(0.0, wait)
    fd = _acquire(path, sidecar, deadline, wait)
    try:
        yield
    finally:
        try:
            os.unlink(sidecar)  # while still holding it: see the module's docstring
        except OSError:
            pass
        os.close(fd)  # releases the lock


def _acquire(path: str, sidecar: str, deadline: float, wait: float) -> int:
    pause = 0.005
    while True:
        try:
            fd = os.open(sidecar, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as e:
            raise BrdfzError(f"cannot open lock file {sidecar}: {e.strerror or e}", path) from None
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    os.close(fd)
                    raise LockTimeoutError(f"another brdfz process has held {os.path.basename(sidecar)} for "
                                           f"{wait:g} s; nothing written (raise --wait, or see what holds it: "
                                           f"fuser {sidecar})", path) from None
                time.sleep(pause)
                pause = min(pause * 2, 0.1)
        try:
            now, held = os.stat(sidecar), os.fstat(fd)
            same = (now.st_dev, now.st_ino) == (held.st_dev, held.st_ino)
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the previous holder deleted it while we waited: lock the current one
