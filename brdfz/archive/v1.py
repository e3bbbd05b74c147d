"""Version 1.x of spec/FORMAT.md (its appendix A): the reader of 1.x files and the 1.0 encoder (kept
for the test vectors; brdfz writes 2.0, v2.py). Which version a file is, is decided in container.py;
what 1.x and 2.x share (record structures, kind bodies) is in records.py.

Decoding runs in two passes so that no size is allocated before it is checked:
  1. structure: file header, every entry record (lengths against limits and the file, running
     CRC-32 check, flags, name, kind), each kind's fixed fields and zstd frame headers (declared
     content sizes against the limits and their sum against MAX_DECODED_TOTAL);
  2. contents: decompression (output capped at the declared size), weights, hashes, metadata.
"""

from __future__ import annotations

import struct
import zlib

from . import layout as L
from .entries import MainnetEntry, ModelEntry, UnknownEntry
from .errors import (
    ChecksumError, InvalidEntryError, InvalidFieldError, LimitError, MetadataError, ReservedBitError,
    TrailingDataError, TruncatedError,
)
from .frames import compress, decompress, frame_header
from .metadata import SchemaViolation, decode_metadata, encode_metadata
from .records import Decoded, Record, decoded_size, encode_body, plan_body, read_entry_name

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_ENTRY_HEADER = struct.Struct("<BBBII")

# ------------------------------------------------------------------------------------ encoding


def _encode_metadata_block(entry) -> tuple[bytes, int]:
    try:
        raw = encode_metadata(entry.metadata)
    except SchemaViolation as e:
        raise InvalidEntryError(f"entry {entry.name!r}: invalid metadata: {e}") from None
    if not raw:
        return b"", 0
    packed = compress(raw)
    if len(packed) < len(raw):
        return packed, L.FLAG_METADATA_ZSTD
    return raw, 0


def encode_entry_v1(entry) -> bytes:
    """Format 1.0: the entry record without its trailing Entry_Check (which depends on the preceding bytes)."""
    if isinstance(entry, MainnetEntry) and L.DTYPE_CODES[entry.dtype] not in L.V1_DTYPE_CODES:
        raise InvalidEntryError(f"entry {entry.name!r}: format 1.0 has no mainnet dtype {entry.dtype}")
    kind, flags, body = encode_body(entry)
    meta, mflag = _encode_metadata_block(entry)
    name = entry.name.encode("utf-8")
    if len(body) > L.MAX_BODY_BYTES:
        raise InvalidEntryError(f"entry {entry.name!r}: body is {len(body)} bytes, the limit is {L.MAX_BODY_BYTES}")
    return _ENTRY_HEADER.pack(kind, flags | mflag, len(name), len(meta), len(body)) + name + meta + body


def encode_archive_v1(entries) -> bytes:
    """A format 1.0 file (kept for the 1.0 test vectors and compatibility tests; brdfz writes 2.0)."""
    entries = list(entries)
    if len(entries) > L.MAX_ENTRIES:
        raise InvalidEntryError(f"{len(entries)} entries, the limit is {L.MAX_ENTRIES}")
    head = L.MAGIC + bytes([1, 0]) + _U16.pack(0) + _U32.pack(len(entries))
    crc = zlib.crc32(head)
    parts = [head, _U32.pack(crc)]
    total = len(head) + 4
    decoded = 0
    for e in entries:
        rec = encode_entry_v1(e)
        crc = zlib.crc32(rec, crc)
        parts += [rec, _U32.pack(crc)]
        total += len(rec) + 4
        decoded += decoded_size(e)
    if total > L.MAX_FILE_SIZE:
        raise InvalidEntryError(f"archive would be {total} bytes, the limit is {L.MAX_FILE_SIZE}")
    if decoded > L.MAX_DECODED_TOTAL:
        raise InvalidEntryError(f"archive would decode to {decoded} bytes, the limit is {L.MAX_DECODED_TOTAL}")
    return b"".join(parts)


# ------------------------------------------------------------------------------------ decoding


def decode_v1(mv: memoryview) -> Decoded:
    """A 1.x file (magic, size and version checked by the caller, ``brdfz.archive.container``)."""
    n = len(mv)
    major, minor = mv[8], mv[9]
    if n < L.FILE_HEADER_SIZE:
        raise TruncatedError(f"truncated file header ({n} of {L.FILE_HEADER_SIZE} bytes)", offset=n)
    crc = zlib.crc32(mv[:16])
    if _U32.unpack_from(mv, 16)[0] != crc:
        raise ChecksumError("file header checksum mismatch (corrupt file)", offset=16)
    hflags = _U16.unpack_from(mv, 10)[0]
    if hflags & L.HEADER_FLAGS_RESERVED:
        raise ReservedBitError(f"reserved bit set in the file header flags (0x{hflags:04x})", offset=10)
    count = _U32.unpack_from(mv, 12)[0]
    if count > L.MAX_ENTRIES:
        raise LimitError(f"entry count {count} exceeds the limit {L.MAX_ENTRIES}", offset=12)
    if count * L.MIN_ENTRY_SIZE > n - L.FILE_HEADER_SIZE:
        raise TruncatedError(
            f"truncated: the header declares {count} entries, {n - L.FILE_HEADER_SIZE} bytes cannot hold them",
            offset=n,
        )

    # ---- pass 1: structure
    records: list[Record] = []
    names: set[str] = set()
    pos = L.FILE_HEADER_SIZE
    for i in range(count):
        where = f"entry #{i} (byte {pos})"
        if n - pos < L.ENTRY_HEADER_SIZE:
            raise TruncatedError(f"truncated: {where}: entry header needs {L.ENTRY_HEADER_SIZE} bytes, {n - pos} left", offset=n)
        kind, eflags, nlen, mlen, blen = _ENTRY_HEADER.unpack_from(mv, pos)
        if nlen == 0:
            raise InvalidFieldError(f"{where}: invalid entry name: Name_Length is 0", offset=pos + 2)
        if mlen > L.MAX_METADATA_BYTES:
            raise LimitError(f"{where}: Metadata_Length {mlen} exceeds the limit {L.MAX_METADATA_BYTES}", offset=pos + 3)
        if blen > L.MAX_BODY_BYTES:
            raise LimitError(f"{where}: Body_Length {blen} exceeds the limit {L.MAX_BODY_BYTES}", offset=pos + 7)
        end = pos + L.ENTRY_HEADER_SIZE + nlen + mlen + blen
        if end + L.CHECK_SIZE > n:
            raise TruncatedError(
                f"truncated: {where} needs {end + L.CHECK_SIZE - pos} bytes, {n - pos} left", offset=n
            )
        crc = zlib.crc32(mv[pos:end], crc)
        if _U32.unpack_from(mv, end)[0] != crc:
            raise ChecksumError(f"{where}: entry checksum mismatch (corrupt file)", offset=end)
        if eflags & L.ENTRY_FLAGS_RESERVED:
            raise ReservedBitError(f"{where}: reserved bit set in the entry flags (0x{eflags:02x})", offset=pos + 1)
        p = pos + L.ENTRY_HEADER_SIZE
        name = read_entry_name(mv, p, nlen, where, names)
        p += nlen
        rec = Record(i, pos, kind, eflags, name, mv[p:p + mlen], mv[p + mlen:end])
        rec.meta_of = _metadata_plan(rec)
        plan_body(rec, 1)
        records.append(rec)
        pos = end + L.CHECK_SIZE
    if pos != n:
        raise TrailingDataError(f"{n - pos} trailing bytes after the last entry (byte {pos})", offset=pos)

    decoded = sum(f.size for r in records for f in r.frames)
    if decoded > L.MAX_DECODED_TOTAL:
        raise LimitError(f"zstd frames declare {decoded} bytes in all, the limit is {L.MAX_DECODED_TOTAL}")

    # ---- pass 2: contents
    entries, skipped, sizes, hashes = [], [], [], {}
    for r in records:
        outs = [decompress(f, r.where) for f in r.frames]  # metadata frame first, then the body's
        meta = r.meta_of(outs)  # validated here; entries are built without it (no second check,
        entry = r.build(outs, {})  # and no canonical-size check: the spec limits the stored form)
        entry.metadata = meta
        if isinstance(entry, ModelEntry):
            if entry.sha256 in hashes:
                raise InvalidFieldError(
                    f"{r.where}: duplicate embedded model (same SHA-256 as {hashes[entry.sha256]!r})", offset=r.offset
                )
            hashes[entry.sha256] = entry.name
        if isinstance(entry, UnknownEntry):
            skipped.append((r.index, r.name, r.kind))
        entries.append(entry)
        sizes.append(L.ENTRY_HEADER_SIZE + len(r.name.encode()) + len(r.meta) + len(r.body) + L.CHECK_SIZE)
    return Decoded((major, minor), entries, skipped, sizes, L.FILE_HEADER_SIZE)


def _metadata_plan(rec: Record):
    """Pass 1 for the Metadata field; returns a function(decompressed frames) -> dict."""
    if rec.flags & L.FLAG_METADATA_ZSTD:
        if len(rec.meta) == 0:
            raise MetadataError(f"{rec.where}: invalid metadata: Metadata_Zstd is set but Metadata_Length is 0")
        rec.frames.append(frame_header(rec.meta, "metadata", L.MAX_METADATA_BYTES, rec.where))
        slot = len(rec.frames) - 1
        return lambda outs: _parse_metadata(rec, outs[slot])
    raw = bytes(rec.meta)
    return lambda outs: _parse_metadata(rec, raw) if raw else {}


def _parse_metadata(rec: Record, raw: bytes) -> dict:
    try:
        return decode_metadata(raw)
    except SchemaViolation as e:
        raise MetadataError(f"{rec.where}: invalid metadata: {e}") from None
