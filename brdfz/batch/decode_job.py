"""One entry of ``brdfz decode --all``: decode it (a dense table, or the entry sampled by a renderer
format) and write its file."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

_ARCHIVES: dict = {}  # archive path -> brdfz.api.Archive, read once per worker


@dataclass(frozen=True)
class DecodeJob:
    archive: str
    entry: str
    target: str
    fmt: str
    model: str | None
    force: bool
    options: dict = field(default_factory=dict)  # the format's own settings (entry_bytes)


def decode_job(job: DecodeJob) -> dict:
    from ..api import open as open_archive
    from ..fileio import atomic_output
    from ..formats.table_output import entry_bytes

    if job.archive not in _ARCHIVES:
        _ARCHIVES[job.archive] = open_archive(job.archive)
    t0 = time.perf_counter()
    data = entry_bytes(_ARCHIVES[job.archive][job.entry], job.fmt, model=job.model, options=job.options)
    dt = time.perf_counter() - t0
    with atomic_output(job.target, force=job.force) as f:
        f.write(data)
    return {"entry": job.entry, "output": job.target, "format": job.fmt, "decode_seconds": round(dt, 4)}
