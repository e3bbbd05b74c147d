"""Byte-level decoder of spec/FORMAT.md (versions 1.x here, 2.x in v2.py) and the 1.0 encoder (kept for
test vectors; brdfz writes 2.0, v2.py). Archive objects live in container.py.

Decoding runs in two passes so that no size is allocated before it is checked:
  1. structure: file header, every entry record (lengths against limits and the file, running
     CRC-32 check, flags, name, kind), each kind's fixed fields and zstd frame headers (declared
     content sizes against the limits and their sum against MAX_DECODED_TOTAL);
  2. contents: decompression (output capped at the declared size), weights, hashes, metadata.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from . import layout as L
from .entries import (
    LatentEntry, MainnetEntry, ModelEntry, UnknownEntry, name_problem, text_problem, widths_problem,
)
from .errors import (
    ArchiveError, BadMagicError, ChecksumError, CompressionError, InvalidEntryError, InvalidFieldError,
    LimitError, MetadataError, ModelHashError, ReservedBitError, TrailingDataError, TruncatedError,
    UnknownKindError, UnsupportedVersionError,
)
from .frames import compress, decompress, frame_header
from .mainnet import decode_weights, payload_size
from .metadata import SchemaViolation, decode_metadata, encode_metadata

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_ENTRY_HEADER = struct.Struct("<BBBII")
MAX_PAYLOAD = 4 * L.MAX_PARAMS + 8 * L.MAX_LAYERS  # the largest mainNet payload (float32)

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


def _encode_body(entry) -> tuple[int, int, bytes]:
    """(kind code, flags, body) of one entry."""
    if isinstance(entry, LatentEntry):
        if len(entry.model_hash) != 32 or not entry.model_name or entry.correction is not None:
            raise InvalidEntryError(f"entry {entry.name!r}: format 1.0 needs the model's full SHA-256 and "
                                    "name, and has no correction block")
        mname = entry.model_name.encode("utf-8")
        body = (
            bytes([entry.dim, len(mname)]) + entry.model_hash + mname + entry.z.astype("<f4").tobytes()
        )
        return L.KIND_LATENT, 0, body
    if isinstance(entry, MainnetEntry):
        head = bytes([L.MAINNET_ARCH_V1, L.DTYPE_CODES[entry.dtype], len(entry.widths) - 1])
        head += b"".join(_U16.pack(w) for w in entry.widths)
        return L.KIND_MAINNET, 0, head + compress(entry.quantized_bytes)
    if isinstance(entry, ModelEntry):
        if entry._frame is None:
            entry._frame = compress(entry.onnx_bytes)
        return L.KIND_MODEL, 0, bytes([L.MODEL_FORMAT_ONNX]) + entry.sha256 + entry._frame
    if isinstance(entry, UnknownEntry):
        return entry.kind_code, L.FLAG_OPTIONAL, entry.body
    raise InvalidEntryError(f"not an archive entry: {entry!r}")


def encode_entry_v1(entry) -> bytes:
    """Format 1.0: the entry record without its trailing Entry_Check (which depends on the preceding bytes)."""
    if isinstance(entry, MainnetEntry) and L.DTYPE_CODES[entry.dtype] not in L.V1_DTYPE_CODES:
        raise InvalidEntryError(f"entry {entry.name!r}: format 1.0 has no mainnet dtype {entry.dtype}")
    kind, flags, body = _encode_body(entry)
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


def decoded_size(e) -> int:
    n = len(encode_metadata(e.metadata))  # an upper bound of the metadata frame's content
    if isinstance(e, MainnetEntry):
        n += len(e.quantized_bytes)
    elif isinstance(e, ModelEntry):
        n += len(e.onnx_bytes)
    return n


# ------------------------------------------------------------------------------------ decoding


@dataclass
class _Record:
    index: int
    offset: int
    kind: int
    flags: int
    name: str
    meta: memoryview
    body: memoryview
    frames: list = field(default_factory=list)
    meta_of: object = None  # callable(decompressed frames) -> metadata dict
    build: object = None  # callable(decompressed frames, metadata) -> entry

    @property
    def where(self) -> str:
        return f"entry #{self.index} {self.name!r} (byte {self.offset})"


@dataclass
class Decoded:
    version: tuple[int, int]
    entries: list
    skipped: list  # (index, name, kind) of unknown optional entries (also kept as UnknownEntry)
    sizes: list  # bytes each entry takes in the file, check included
    header_size: int = L.FILE_HEADER_SIZE  # bytes of the file header (2.0: model table, metadata block)


def read_entry_name(mv, p: int, nlen: int, where: str, names: set) -> str:
    """The entry name at ``mv[p:p + nlen]``: valid UTF-8, allowed characters, unique in ``names`` (added)."""
    try:
        name = bytes(mv[p:p + nlen]).decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidFieldError(f"{where}: invalid entry name: not valid UTF-8", offset=p) from None
    why = name_problem(name)
    if why:
        raise InvalidFieldError(f"{where}: invalid entry name {name!r}: {why}", offset=p)
    if name in names:
        raise InvalidFieldError(f"{where}: duplicate entry name {name!r}", offset=p)
    names.add(name)
    return name


def decode_archive(data, path: str = "<bytes>") -> Decoded:
    try:
        return _decode(memoryview(data).cast("B"), path)
    except ArchiveError as e:
        if e.path is None:
            e.path = path
            e.args = (f"{path}: {e.message}",)
        raise


def _decode(mv: memoryview, path: str) -> Decoded:
    n = len(mv)
    if n > L.MAX_FILE_SIZE:
        raise LimitError(f"file is {n} bytes, the limit is {L.MAX_FILE_SIZE}")
    k = min(n, len(L.MAGIC))
    if bytes(mv[:k]) != L.MAGIC[:k]:
        raise BadMagicError("not a brdfz archive (bad magic number)", offset=0)
    if n < 10:
        raise TruncatedError(f"truncated file header ({n} of {L.FILE_HEADER_SIZE} bytes)", offset=n)
    major, minor = mv[8], mv[9]
    if major not in L.READ_MAJORS:
        raise UnsupportedVersionError(
            f"unsupported version {major}.{minor} (this reader reads versions 1.x and 2.x)", offset=8
        )
    if major == 2:
        from .v2 import decode_v2

        return decode_v2(mv)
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
    records: list[_Record] = []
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
        rec = _Record(i, pos, kind, eflags, name, mv[p:p + mlen], mv[p + mlen:end])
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


def _metadata_plan(rec: _Record):
    """Pass 1 for the Metadata field; returns a function(decompressed frames) -> dict."""
    if rec.flags & L.FLAG_METADATA_ZSTD:
        if len(rec.meta) == 0:
            raise MetadataError(f"{rec.where}: invalid metadata: Metadata_Zstd is set but Metadata_Length is 0")
        rec.frames.append(frame_header(rec.meta, "metadata", L.MAX_METADATA_BYTES, rec.where))
        slot = len(rec.frames) - 1
        return lambda outs: _parse_metadata(rec, outs[slot])
    raw = bytes(rec.meta)
    return lambda outs: _parse_metadata(rec, raw) if raw else {}


def _parse_metadata(rec: _Record, raw: bytes) -> dict:
    try:
        return decode_metadata(raw)
    except SchemaViolation as e:
        raise MetadataError(f"{rec.where}: invalid metadata: {e}") from None


def plan_body(rec: _Record, major: int, plan_latent=None) -> None:
    """Pass 1 of an entry's body (the kind's fixed fields, frame headers); sets ``rec.build``.
    ``plan_latent(rec)`` plans a 2.0 latent body (its layout differs from 1.x)."""
    body, where = rec.body, rec.where
    if rec.kind == L.KIND_LATENT and plan_latent is not None:
        plan_latent(rec)
    elif rec.kind == L.KIND_LATENT:
        if len(body) < L.LATENT_FIXED_SIZE:
            raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes, at least {L.LATENT_FIXED_SIZE})")
        d, mlen = body[0], body[1]
        if not 1 <= d <= L.MAX_LATENT_DIM:
            raise InvalidFieldError(f"{where}: invalid latent dimension {d} (1 to {L.MAX_LATENT_DIM})")
        need = L.LATENT_FIXED_SIZE + mlen + 4 * d
        if len(body) != need:
            raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes, fields need {need})")
        mhash = bytes(body[2:34])
        try:
            mname = bytes(body[34:34 + mlen]).decode("utf-8")
        except UnicodeDecodeError:
            raise InvalidFieldError(f"{where}: invalid model name: not valid UTF-8") from None
        why = text_problem(mname, L.MAX_MODEL_NAME_BYTES)
        if why:
            raise InvalidFieldError(f"{where}: invalid model name {mname!r}: {why}")
        z = np.frombuffer(body, dtype="<f4", count=d, offset=34 + mlen).astype(np.float32)
        if not np.all(np.isfinite(z)):
            raise InvalidFieldError(f"{where}: latent holds a non-finite value (NaN or infinity)")
        rec.build = lambda outs, meta: LatentEntry(rec.name, z, mhash, mname, meta)
    elif rec.kind == L.KIND_MAINNET:
        if len(body) < 3:
            raise InvalidFieldError(f"{where}: mainnet body size mismatch ({len(body)} bytes)")
        arch, code, nl = body[0], body[1], body[2]
        if arch != L.MAINNET_ARCH_V1:
            raise InvalidFieldError(f"{where}: unsupported mainnet architecture {arch}")
        if code not in L.DTYPE_NAMES or (major == 1 and code not in L.V1_DTYPE_CODES):
            raise InvalidFieldError(f"{where}: unknown mainnet dtype code {code}")
        dtype = L.DTYPE_NAMES[code]
        if not 1 <= nl <= L.MAX_LAYERS:
            raise InvalidFieldError(f"{where}: invalid mainnet layer count {nl} (1 to {L.MAX_LAYERS})")
        head = 3 + 2 * (nl + 1)
        if len(body) < head:
            raise InvalidFieldError(f"{where}: mainnet body size mismatch ({len(body)} bytes, widths need {head})")
        widths = tuple(_U16.unpack_from(body, 3 + 2 * j)[0] for j in range(nl + 1))
        why = widths_problem(widths)
        if why:
            cls = LimitError if "limit" in why else InvalidFieldError
            raise cls(f"{where}: invalid mainnet widths: {why}")
        need = payload_size(widths, dtype)
        rec.frames.append(frame_header(body[head:], "mainnet payload", MAX_PAYLOAD, where, expected=need))
        slot = len(rec.frames) - 1

        def build_mainnet(outs, m):
            try:
                layers = decode_weights(outs[slot], widths, dtype)
            except ValueError as e:
                raise InvalidFieldError(f"{where}: invalid mainnet weights: {e}") from None
            try:
                return MainnetEntry(rec.name, layers, dtype, m, _payload=bytes(outs[slot]))
            except InvalidEntryError as e:  # cannot happen for a payload decode_weights accepted
                raise InvalidFieldError(f"{where}: {e.message}") from None

        rec.build = build_mainnet
    elif rec.kind == L.KIND_MODEL:
        if len(body) < L.MODEL_FIXED_SIZE:
            raise InvalidFieldError(f"{where}: model body size mismatch ({len(body)} bytes)")
        fmt = body[0]
        if fmt != L.MODEL_FORMAT_ONNX:
            raise InvalidFieldError(f"{where}: unsupported model format {fmt}")
        digest = bytes(body[1:33])
        rec.frames.append(frame_header(body[33:], "model", L.MAX_MODEL_BYTES, where))
        slot = len(rec.frames) - 1

        def build_model(outs, m):
            onnx = outs[slot]
            if len(onnx) == 0:
                raise InvalidFieldError(f"{where}: embedded model is empty")
            entry = ModelEntry(rec.name, onnx, m)
            if entry.sha256 != digest:
                raise ModelHashError(f"{where}: model hash mismatch (the embedded model is not the one its SHA-256 names)")
            entry._frame = bytes(body[33:])
            return entry

        rec.build = build_model
    elif rec.kind == 0:
        raise InvalidFieldError(f"{where}: invalid entry kind 0")
    elif rec.flags & L.FLAG_OPTIONAL:
        raw = bytes(body)
        rec.build = lambda outs, meta: UnknownEntry(rec.name, rec.kind, raw, meta)
    else:
        raise UnknownKindError(f"{where}: unknown entry kind {rec.kind} without the Optional flag (cannot skip it)")


# ------------------------------------------------------------------- the current writer (2.0)


def encode_archive(entries) -> bytes:
    """A canonical format 2.0 file of ``entries`` (what brdfz writes)."""
    from .v2 import encode_archive_v2

    return encode_archive_v2(entries)[0]


def encode_entry(entry) -> bytes:
    """The 2.0 entry record without its Entry_Check (in an archive whose model table starts with the
    entry's model; JSON metadata goes to the file header's metadata block, not here)."""
    from .v2 import encode_record

    models = {entry.model_id: 0} if isinstance(entry, LatentEntry) else {}
    return encode_record(entry, models)[0]


def entry_size(entry) -> int:
    """Bytes the entry's record takes in a 2.0 archive (header, name, compact metadata, body, check);
    shared header costs (model table, metadata block) are in :mod:`brdfz.archive.sizes`."""
    return len(encode_entry(entry)) + L.CHECK_SIZE
