"""Decoded tables of latent entries, kept for the next render ($BRDFZ_CACHE/render or ./.cache/brdfz/render).

A latent entry renders through its decoded table, and decoding costs seconds (the shared decoder at
every one of the 1.1 million bins above the horizon) where the render itself costs about as much.
Rendering the same library again (a preview after each edit of another entry, a contact sheet, a
bench) reuses the tables: each is stored as the renderer's padded float32 array (23.6 MB, ``.npy``)
under a key that hashes everything that decoding depends on: the model's identity, the latent, and
the entry's decoding options (correction, mean-cosine convention), never its name. Writes are
atomic (temporary file, fsync, rename); an unreadable cache file is ignored and rewritten.
``BRDFZ_RENDER_CACHE=0`` turns the cache off.
"""

from __future__ import annotations

import hashlib
import os

import numpy as np

from .table import PADDED_SHAPE

VERSION = b"brdfz-render-table-1"


def enabled() -> bool:
    return os.environ.get("BRDFZ_RENDER_CACHE", "1") not in ("0", "", "no", "off")


def entry_key(entry) -> str:
    """Hex key of what a latent entry decodes to."""
    h = hashlib.sha256(VERSION)
    h.update(bytes(getattr(entry, "model_hash", b"")))
    h.update(np.ascontiguousarray(entry.z, dtype="<f4").tobytes())
    try:
        from ..archive.correction import entry_decoding
    except ImportError:  # a codec without per-entry decoding options
        correction, mean_cos = None, False
    else:
        correction, mean_cos = entry_decoding(entry)
    h.update(b"c" + (np.ascontiguousarray(correction, dtype="<f8").tobytes() if correction is not None else b""))
    h.update(b"m1" if mean_cos else b"m0")
    res = getattr(entry, "residual", None)
    if res is not None:  # the residual's stored form: dtype, widths, weight bytes
        h.update(b"r" + res.dtype.encode() + bytes(str(res.widths), "ascii") + res.quantized_bytes)
    return h.hexdigest()[:32]


def _path(key: str) -> str:
    from ..corpus.cache import cache_dir

    return os.path.join(cache_dir("render"), f"{key}.npy")


def load(key: str) -> np.ndarray | None:
    if not enabled():
        return None
    p = _path(key)
    try:
        a = np.load(p, allow_pickle=False)
    except (OSError, ValueError):
        return None
    if a.shape != PADDED_SHAPE or a.dtype != np.float32:
        return None
    return a


def store(key: str, padded: np.ndarray) -> None:
    if not enabled():
        return
    p = _path(key)
    tmp = f"{p}.{os.getpid()}.tmp"
    try:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(padded, dtype=np.float32), allow_pickle=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError:  # a read-only or full disk only costs the next render a decode
        try:
            os.remove(tmp)
        except OSError:
            pass
