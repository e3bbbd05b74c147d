"""Safe output: write to a temporary file in the target folder, fsync, then rename.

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
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp creates 0600; give what open() would
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if os.path.exists(path) and not force:  # appeared while we were writing
            raise OutputExistsError("already exists; use -f to overwrite", path)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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
