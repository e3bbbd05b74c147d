"""One entry of ``brdfz decode --all``: decode it into a dense table and write its file."""

from __future__ import annotations

import time
from dataclasses import dataclass

_ARCHIVES: dict = {}  # archive path -> Archive, read once per worker
_RUNTIMES: dict = {}


@dataclass(frozen=True)
class DecodeJob:
    archive: str
    entry: str
    target: str
    fmt: str
    model: str | None
    force: bool


def decode_job(job: DecodeJob) -> dict:
    from ..archive import read_archive
    from ..codec import decode_entry
    from ..fileio import atomic_output
    from ..formats.table_output import table_bytes
    from ..runtime.model import NPRuntime

    if job.archive not in _ARCHIVES:
        _ARCHIVES[job.archive] = read_archive(job.archive)
    arch = _ARCHIVES[job.archive]
    runtime = None
    if job.model:
        if job.model not in _RUNTIMES:
            _RUNTIMES[job.model] = NPRuntime(job.model)
        runtime = _RUNTIMES[job.model]
    t0 = time.perf_counter()
    table = decode_entry(arch[job.entry], arch, runtime)
    dt = time.perf_counter() - t0
    with atomic_output(job.target, force=job.force) as f:
        f.write(table_bytes(table, job.fmt))
    return {"entry": job.entry, "output": job.target, "format": job.fmt, "decode_seconds": round(dt, 4)}
