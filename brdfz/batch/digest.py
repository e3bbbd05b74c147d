"""The source digest: what ``encode --update`` compares to know an entry is already up to date.

SHA-256 over the input file's bytes, its base name (the default entry name comes from it) and the
settings that shape the entry (canonical JSON, so the same settings always give the same digest),
truncated to 16 bytes (hex): collisions are out of reach for a library of 65,536 entries, and each
entry pays 32 characters for it. Stored as ``metadata["encoder"]["source_digest"]``.
"""

from __future__ import annotations

import hashlib
import json
import os

DIGEST_KEY = "source_digest"
_DOMAIN = b"brdfz source digest 1\0"


def source_digest(data: bytes, path: str, settings: dict) -> str:
    h = hashlib.sha256(_DOMAIN)
    h.update(json.dumps({"file": os.path.basename(path), "settings": settings}, sort_keys=True,
                        separators=(",", ":")).encode())
    h.update(b"\0")
    h.update(data)
    return h.hexdigest()[:32]


def entry_digest(entry) -> str | None:
    enc = (entry.metadata or {}).get("encoder")
    value = enc.get(DIGEST_KEY) if isinstance(enc, dict) else None
    return value if isinstance(value, str) else None


def with_digest(entry, digest: str):
    """``entry`` with the digest in its metadata (validated as any metadata is)."""
    from ..archive.metadata import encode_metadata

    meta = json.loads(json.dumps(entry.metadata or {}))
    enc = meta.get("encoder") if isinstance(meta.get("encoder"), dict) else {}
    meta["encoder"] = dict(enc, **{DIGEST_KEY: digest})
    encode_metadata(meta)  # raises on anything the schema refuses
    entry.metadata = meta
    return entry
