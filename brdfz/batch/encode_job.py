"""One input of ``brdfz encode``: read, encode, put in storage form. Runs in a worker or in-process."""

from __future__ import annotations

import time
from dataclasses import dataclass



@dataclass(frozen=True)
class EncodeJob:
    path: str  # the input ("-": ``data`` holds stdin)
    options: dict  # keyword arguments of brdfz.api.encode_settings
    model: str | None
    metadata_mode: str
    latent_dtype: str
    entry_name: str | None = None
    digest: str | None = None  # stored in the entry when set (encode --update)
    data: bytes | None = None


def encode_job(job: EncodeJob) -> dict:
    """The stored entry and the report row of one input; a bad input raises a BrdfzError naming it."""
    from ..api import encode
    from ..errors import BrdfzError
    from .digest import with_digest

    t0 = time.perf_counter()
    try:
        entry = encode(job.path if job.data is None else job.data, **job.options, name=job.entry_name,
                       metadata=job.metadata_mode, latent_dtype=job.latent_dtype, model=job.model,
                       filename=job.path)
    except BrdfzError as e:
        raise type(e)(e.message, e.path or job.path) from None
    raw = with_digest(entry.raw, job.digest) if job.digest else entry.raw
    row = {"input": job.path, "entry": raw.name, "mode": job.options.get("mode", "latent"),
           **entry.encoding, "worker_seconds": round(time.perf_counter() - t0, 4)}
    return {"entry": raw, "row": row}
