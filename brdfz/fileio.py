"""Safe output: write to a temporary file in the target folder, fsync, rename, fsync the folder.

An interrupted or failed write never leaves a half-written file and never destroys an existing one.
"""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from typing import BinaryIO, Iterator

from .errors import OutputExistsError


@contextmanager
def atomic_output(path: str, force: bool = False) -> Iterator[BinaryIO]:
    """Yield a binary file object; on clean exit it replaces ``path`` atomically.

    ``path == "-"`` writes to stdout (nothing to protect). Without ``force`` an existing
    ``path`` raises :class:`OutputExistsError` before anything is written.
    """
    if path == "-":
        out = sys.stdout.buffer
        yield out
        out.flush()
        return
    if os.path.exists(path) and not force:
        raise OutputExistsError("already exists; use -f to overwrite", path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path) + f"{os.getpid()}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp creates 0600; give what open() would
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if os.path.exists(path) and not force:  # appeared while we were writing
            raise OutputExistsError("already exists; use -f to overwrite", path)
        os.replace(tmp, path)
        _fsync_folder(folder)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _temp_prefix(path: str) -> str:
    return "." + os.path.basename(path) + "."


def remove_stale_temps(path: str) -> list[str]:
    """Delete the temporary files that writers of ``path`` killed mid-write (kill -9, power cut)
    left beside it: those whose writing process (its id is in the name) no longer runs.

    Call it only while holding ``path``'s library lock, so no live writer's file is in question.
    Returns the names removed.
    """
    folder = os.path.dirname(os.path.abspath(path))
    prefix, removed = _temp_prefix(path), []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(prefix) and name.endswith(".tmp")):
            continue
        pid = name[len(prefix):].split(".", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _running(int(pid)):
            try:
                os.unlink(os.path.join(folder, name))
                removed.append(name)
            except OSError:
                pass
    return removed


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def _fsync_folder(folder: str) -> None:
    """Make the rename itself durable: without it a power cut can bring back the old file."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return  # not every platform opens folders; the rename is still atomic
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str, data: bytes, force: bool = False) -> None:
    with atomic_output(path, force=force) as f:
        f.write(data)


def read_input(path: str) -> bytes:
    """Read a whole input file, or stdin for ``-``."""
    if path == "-":
        return sys.stdin.buffer.read()
    with open(path, "rb") as f:
        return f.read()
