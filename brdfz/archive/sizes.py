"""What an entry costs in storage under the current writer (format 2.0): its own record plus its
share of the file header (fixed fields, model table) and of the metadata block.

``brdfz bench`` reports :func:`entry_cost` with ``library_size`` = the number of materials benched:
bytes per BRDF = the entry's record + its JSON metadata + the shared header / library size.
"""

from __future__ import annotations

from . import layout as L
from .layout import CHECK_SIZE
from .v2 import encode_archive, encode_archive_v2, entry_size, header_bytes, model_table
from .varint import encode_varint


def standalone_size(entry) -> int:
    """Bytes of a .brdfz file holding only ``entry`` (what ``brdfz encode`` writes for one input)."""
    return len(encode_archive([entry]))


def header_costs(entry) -> tuple[int, int]:
    """(shared, own) header bytes of a one-entry archive: ``shared`` is the fixed part, the counts
    and the model table; ``own`` is the entry's part of the metadata block (0 unless its metadata
    is JSON)."""
    _, header = encode_archive_v2([entry])
    shared = len(header_bytes(model_table([entry]), [], 1)) + CHECK_SIZE
    return shared, header - shared


def entry_cost(entry, library_size: int = 1) -> float:
    """Bytes per BRDF of ``entry`` in a library of ``library_size`` such entries: its record, its
    metadata, and 1/library_size of the shared header (model table included)."""
    shared, own = header_costs(entry)
    return entry_size(entry) + own + shared / max(1, int(library_size))


def archive_costs(archive) -> list[float]:
    """Per entry of a written archive: record size + header size / number of entries."""
    entries = list(archive)
    data, header = encode_archive_v2(entries)
    n = max(1, len(entries))
    return [entry_size(e) + header / n for e in entries]


# --- the format's arithmetic (spec section 18), for sizes known before anything is encoded ---------

def _varints(*values) -> int:
    return sum(len(encode_varint(int(v))) for v in values)


def header_size(model_names=(), metadata_bytes: int = 0, entries: int = 1) -> int:
    """A 2.0 file header (spec section 4): the fixed fields, three varints, one model record per
    model (an empty name: brdfz's compact form), the metadata block and the check."""
    table = sum(L.MODEL_ID_SIZE + 1 + len(m.encode("utf-8")) for m in model_names)
    return (L.V2_FIXED_HEADER_SIZE + _varints(entries, len(model_names), metadata_bytes) + table
            + metadata_bytes + CHECK_SIZE)


def record_size(name: str, compact_items: int, body: int) -> int:
    """A 2.0 entry record (spec section 5): kind, flags, three varints, name, compact metadata
    (``compact_items`` 3-byte items), body and check."""
    n, c = len(name.encode("utf-8")), L.COMPACT_ITEM_SIZE * compact_items
    return 2 + _varints(n, c, body) + n + c + body + CHECK_SIZE


def latent_body_size(dim: int, dtype: str = "float16", correction_values: int | None = None,
                     residual_body: int = 0) -> int:
    """A latent body (spec section 7.1) with a one-byte model index: dimension, dtype and Z, then
    the correction block (``correction_values`` values; present with a residual network too) and
    the residual network's body."""
    body = 1 + 2 + L.LATENT_DTYPE_SIZES[dtype] * int(dim)
    if correction_values is not None or residual_body:
        body += 2 + 2 * (correction_values or 0) + residual_body
    return body


def mainnet_body_size(widths, payload_frame: int) -> int:
    """A mainNet body (spec section 7.2; a residual network's fields alike): Arch, Dtype,
    Layer_Count, the widths and the payload's zstd frame of ``payload_frame`` bytes."""
    return 3 + 2 * len(widths) + int(payload_frame)


__all__ = ["standalone_size", "header_costs", "entry_cost", "archive_costs", "header_size", "record_size",
           "latent_body_size", "mainnet_body_size"]
