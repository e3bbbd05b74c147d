"""One input of ``brdfz encode``: read, encode, put in storage form. Runs in a worker or in-process."""

from __future__ import annotations

import time
from dataclasses import dataclass

_RUNTIMES: dict = {}  # one model per worker process, loaded by its first task


@dataclass(frozen=True)
class EncodeJob:
    path: str  # the input ("-": ``data`` holds stdin)
    settings: dict  # EncodeSettings fields
    model: str | None
    metadata_mode: str
    latent_dtype: str
    entry_name: str | None = None
    digest: str | None = None  # stored in the entry when set (encode --update)
    data: bytes | None = None


def runtime_for_job(model: str | None):
    from ..runtime.model import NPRuntime

    if model not in _RUNTIMES:
        _RUNTIMES[model] = NPRuntime(model)
    return _RUNTIMES[model]


def read_source(path: str) -> bytes:
    from ..errors import FormatError

    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None


def encode_job(job: EncodeJob) -> dict:
    """The stored entry and the report row of one input; a bad input raises a BrdfzError naming it."""
    from ..archive.storage import stored_form
    from ..codec import EncodeSettings
    from ..levels import encode_at_level
    from ..errors import BrdfzError
    from ..formats import load_observations
    from .digest import with_digest

    t0 = time.perf_counter()
    data = job.data if job.data is not None else read_source(job.path)
    try:
        obs = load_observations(job.path, data)
        res = encode_at_level(obs, runtime_for_job(job.model), EncodeSettings(**job.settings),
                                  source_file=job.path, name=job.entry_name)
    except BrdfzError as e:
        raise type(e)(e.message, e.path or job.path) from None
    entry = stored_form(res.entry, job.metadata_mode, job.latent_dtype)
    if job.digest:
        entry = with_digest(entry, job.digest)
    row = {"input": job.path, "entry": entry.name, "mode": job.settings.get("mode", "latent"),
           "observations": res.n_observations, "seconds": {k: round(v, 4) for k, v in res.seconds.items()},
           "worker_seconds": round(time.perf_counter() - t0, 4)}
    if res.candidates:
        row.update(kept=res.choice, check_psnr=res.candidates)
    if res.level:  # the size knob: the level stored, and the CHECK score of each level tried
        row.update(level=res.level, level_check_psnr=res.level_scores)
    return {"entry": entry, "row": row}
