"""What an entry costs in storage under the current writer (format 2.0): its own record plus its
share of the file header (fixed fields, model table) and of the metadata block.

``brdfz bench`` reports :func:`entry_cost` with ``library_size`` = the number of materials benched:
bytes per BRDF = the entry's record + its JSON metadata + the shared header / library size.
"""

from __future__ import annotations

from .codec import encode_archive, entry_size
from .layout import CHECK_SIZE
from .v2 import encode_archive_v2, header_bytes, model_table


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


__all__ = ["standalone_size", "header_costs", "entry_cost", "archive_costs"]
