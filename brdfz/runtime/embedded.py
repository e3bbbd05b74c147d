"""A decoder embedded in an archive (``ModelEntry``): decodes latents without the shipped model.

The model entry carries the decoder's ONNX bytes and, in its metadata (``extra.model``), the
conventions the decoder needs (feature map, value mapping, table decode; ``brdfz.conventions``),
written by ``brdfz encode --embed-model``. A model entry without them is an older brdfz model
(np7 conventions).
"""

from __future__ import annotations

import hashlib
from functools import cached_property

from ..conventions import BRDFZ_NP7
from .model import NPRuntime

# What a model entry's metadata carries of the model folder's manifest.
EMBEDDED_KEYS = ("conventions", "table_decode", "config", "traits")


def embedded_metadata(runtime: NPRuntime) -> dict:
    """The metadata to store with an embedded copy of ``runtime``'s decoder."""
    return {"source_format": "onnx",
            "extra": {"model": {k: runtime.manifest[k] for k in EMBEDDED_KEYS if k in runtime.manifest}}}


class EmbeddedDecoder(NPRuntime):
    """Decode-only runtime over a model entry (no encoder, aggregator or hyperNet)."""

    def __init__(self, model_entry, threads: int | None = None):
        from ..conventions import Conventions

        meta = dict(((model_entry.metadata or {}).get("extra") or {}).get("model") or {})
        self.folder = None
        self.manifest = {"name": model_entry.name, "conventions": meta.get("conventions", BRDFZ_NP7),
                         "traits": meta.get("traits", {}),
                         "table_decode": meta.get("table_decode", {}), "files": {},
                         "config": meta.get("config", {})}
        self.name = model_entry.name
        self.onnx_bytes = model_entry.onnx_bytes
        self.latent_dim = int(self.manifest["config"].get("latent_dim", 0)) or None
        self.conventions = Conventions.from_manifest(self.manifest, f"embedded model {model_entry.name!r}")
        self.threads = threads
        self.precision = "fp32"

    @cached_property
    def decoder_bytes(self) -> bytes:
        return self.onnx_bytes

    @cached_property
    def sha256(self) -> bytes:
        return hashlib.sha256(self.onnx_bytes).digest()
