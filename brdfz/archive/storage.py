"""What brdfz stores by default (format 2.0): the storage form of an encoded entry.

``brdfz encode`` stores latents as float16 (``DEFAULT_LATENT_DTYPE``) and compact metadata
(``DEFAULT_METADATA``): only the encoder's error estimates, as 3-byte items, and the model by its ID
without its name. ``--metadata full`` keeps the whole provenance (source file and format, encoder
settings, all error estimates, the model's name); ``--latent-dtype float32`` keeps z exact.
"""

from __future__ import annotations

from .compact import compact_metadata
from .entries import DEFAULT_LATENT_DTYPE, LATENT_DTYPES, LatentEntry, MainnetEntry
from .errors import InvalidEntryError

METADATA_MODES = ("compact", "full")
DEFAULT_METADATA = "compact"
# The mainNet storage brdfz encode writes: mixed8 (Dtype 5), 2,514 payload bytes against float16's
# 4,518, within 0.3 dB of float16's renders on average over the 19 RGL files and 40 NBRDF tables
# (benchmarks/mainnet_quantization.py; README "mainNet storage").
DEFAULT_MAINNET_DTYPE = "mixed8"

__all__ = ["DEFAULT_LATENT_DTYPE", "DEFAULT_METADATA", "LATENT_DTYPES", "METADATA_MODES", "stored_form"]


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
                           meta, dtype=latent_dtype, correction=entry.correction)
    if isinstance(entry, MainnetEntry):
        return MainnetEntry(entry.name, entry.layers, entry.dtype, meta, _payload=entry.quantized_bytes)
    return entry
