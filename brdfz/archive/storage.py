"""What brdfz stores by default (format 2.0): the storage form of an encoded entry.

``brdfz encode`` stores latents as float16 (``DEFAULT_LATENT_DTYPE``) and compact metadata
(``DEFAULT_METADATA``): only the encoder's error estimates, as 3-byte items, and the model by its ID
without its name. ``--metadata full`` keeps the whole provenance (source file and format, encoder
settings, all error estimates, the model's name); ``--latent-dtype float32`` keeps z exact.
"""

from __future__ import annotations

import os
from typing import Callable

from ..fileio import remove_stale_temps
from .compact import compact_metadata
from .container import Archive, read_archive, write_archive
from .entries import DEFAULT_LATENT_DTYPE, LATENT_DTYPES, LatentEntry, MainnetEntry
from .errors import InvalidEntryError
from .lock import DEFAULT_WAIT_SECONDS, library_lock

METADATA_MODES = ("compact", "full")
DEFAULT_METADATA = "compact"
# The mainNet storage brdfz encode writes: mixed8 (Dtype 5), about half float16's payload and
# rendering about as well after its quantization-aware fit (docs/research.md, "mainNet storage").
DEFAULT_MAINNET_DTYPE = "mixed8"
# Every mainNet Dtype of the spec, in the order ``--dtype`` lists them.
MAINNET_DTYPES = ("float16", "mixed8", "mixed", "int8", "float32")

__all__ = ["DEFAULT_LATENT_DTYPE", "DEFAULT_METADATA", "DEFAULT_WAIT_SECONDS", "LATENT_DTYPES", "MAINNET_DTYPES", "METADATA_MODES",
           "save_archive", "stored_form", "update_library"]


def stored_form(entry, metadata: str = DEFAULT_METADATA, latent_dtype: str = DEFAULT_LATENT_DTYPE):
    """``entry`` as brdfz stores it: metadata ``"compact"`` or ``"full"``; latent z in ``latent_dtype``
    (float16 or float32; mainNet and other entries keep their own storage). Returns a new entry."""
    if metadata not in METADATA_MODES:
        raise InvalidEntryError(f"metadata must be one of {', '.join(METADATA_MODES)}, got {metadata!r}")
    if latent_dtype not in LATENT_DTYPES:
        raise InvalidEntryError(f"latent dtype must be one of {', '.join(LATENT_DTYPES)}, got {latent_dtype!r}")
    meta = compact_metadata(entry.metadata) if metadata == "compact" else dict(entry.metadata)
    if isinstance(entry, LatentEntry):
        if metadata == "full" and isinstance(meta.get("encoder"), dict):
            meta["encoder"] = dict(meta["encoder"], latent_dtype=latent_dtype)
        return LatentEntry(entry.name, entry.z, entry.model_hash, entry.model_name if metadata == "full" else "",
                           meta, dtype=latent_dtype, correction=entry.correction, residual=entry.residual)
    if isinstance(entry, MainnetEntry):
        return MainnetEntry(entry.name, entry.layers, entry.dtype, meta, _payload=entry.quantized_bytes)
    return entry


def update_library(path: str, change: Callable[[Archive], Archive | None], wait: float = DEFAULT_WAIT_SECONDS,
                   create: bool = True) -> Archive:
    """Apply ``change`` to the library at ``path`` without losing a concurrent writer's update.

    Under the library's exclusive lock (``path + ".lock"``, waiting up to ``wait`` seconds, then
    :class:`~brdfz.archive.lock.LockTimeoutError`): read the library as it is now (an empty
    :class:`Archive` if ``path`` is missing and ``create``), call ``change(library)``, which edits it
    in place or returns a new archive, and write the result atomically (temp file, fsync, rename,
    fsync of the folder). Temporary files of writers killed mid-write are removed. If ``change``
    raises, nothing is written. If the bytes come out identical,
    the file is left untouched. Returns the archive as written.

    Every brdfz command that saves into an existing archive goes through here, so two writers
    started together both see their changes in the result, in the order they got the lock.
    """
    with library_lock(path, wait):
        remove_stale_temps(path)
        if os.path.exists(path):
            lib = read_archive(path)
            before = lib.to_bytes()
        elif create:
            lib, before = Archive(), None
        else:
            from ..errors import BrdfzError

            raise BrdfzError("no such library", path)
        result = change(lib)
        lib = lib if result is None else result
        if lib.to_bytes() != before:
            write_archive(lib, path, force=True)
    return lib


def save_archive(archive: Archive, path: str, force: bool = False, wait: float = DEFAULT_WAIT_SECONDS) -> None:
    """Write ``archive`` to ``path`` (a whole replacement, so ``force`` is needed if it exists), holding
    the lock a library writer holds when ``path`` exists: a replacement never lands in the middle of
    another writer's read-modify-write. ``"-"`` writes stdout."""
    if path == "-" or not os.path.exists(path):
        # A new file needs no lock (and gets no sidecar): the atomic write refuses to replace a file
        # that appeared meanwhile unless ``force``.
        write_archive(archive, path, force=force)
        return
    if not force:
        write_archive(archive, path, force=False)  # the usual "already exists" error
    with library_lock(path, wait):
        remove_stale_temps(path)
        write_archive(archive, path, force=force)
