"""Format 2.0 (spec/FORMAT.md): the writer, and the reader of 2.x files.

2.0 keeps 1.0's running CRC-32, kinds, mainNet and model bodies and zstd rules, and changes what
made small entries big: the file header names each latent model once (a model table of 16-byte
model IDs and names) and holds the JSON metadata of all entries as one block (one zstd frame for a
library, so repeated keys cost little); entry records use varints; a latent body is a model index,
its dimension and dtype (float16 or float32) and an optional correction block; error estimates
can be stored as 3-byte compact items in the record. The two decoding passes are as in 1.x.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from . import layout as L
from .compact import decode_compact, encode_compact, is_compact
from .entries import CORRECTION_RESIDUAL, STORED_CORRECTION_SIZES, LatentEntry, MainnetEntry, ModelEntry, UnknownEntry, text_problem
from .errors import (
    ChecksumError, InvalidEntryError, InvalidFieldError, LimitError, MetadataError, ReservedBitError,
    TrailingDataError, TruncatedError,
)
from .frames import compress, decompress, frame_header
from .metadata import SchemaViolation, decode_metadata_list, encode_metadata_list
from .records import (
    Decoded, Record, decoded_size, encode_body, mainnet_body, plan_body, plan_mainnet_fields, read_entry_name,
)
from .varint import VarintError, decode_varint, encode_varint

_U32 = struct.Struct("<I")

# ------------------------------------------------------------------------------------ writing


def model_table(entries) -> list[tuple[bytes, str]]:
    """(model ID, name) of the latent entries' models, in order of first use; the name is the first
    non-empty ``model_name`` among the entries of that model."""
    order: dict[bytes, str] = {}
    for e in entries:
        if isinstance(e, LatentEntry):
            mid = e.model_id
            if mid not in order or not order[mid]:
                order[mid] = e.model_name if mid not in order or e.model_name else order[mid]
    return list(order.items())


def _latent_body(e: LatentEntry, index: int) -> bytes:
    code = L.LATENT_DTYPE_CODES[e.dtype]
    z = e.z.astype("<f4" if e.dtype == "float32" else "<f2").tobytes()
    body = encode_varint(index) + bytes([e.dim, code]) + z
    kind = e.stored_correction_kind
    if kind:
        values = np.zeros(0, np.float32) if e.correction is None else e.correction[1]
        body += bytes([kind, values.size]) + values.astype("<f2").tobytes()
    if e.residual is not None:
        body += mainnet_body(e.residual)
    return body


def _metadata_form(e) -> tuple[int, bytes, dict | None]:
    """(flag bits, compact bytes, JSON object for the metadata block or None)."""
    if not e.metadata:
        return 0, b"", None
    if is_compact(e.metadata):
        return L.V2_FLAG_COMPACT_METADATA, encode_compact(e.metadata), None
    return L.V2_FLAG_JSON_METADATA, b"", e.metadata


def encode_record(e, models: dict[bytes, int]) -> tuple[bytes, dict | None]:
    """(record without its Entry_Check, the entry's JSON metadata for the block or None)."""
    if isinstance(e, LatentEntry):
        kind, flags, body = L.KIND_LATENT, 0, _latent_body(e, models[e.model_id])
    else:
        kind, flags, body = encode_body(e)
    mflag, compact, meta = _metadata_form(e)
    name = e.name.encode("utf-8")
    if len(body) > L.MAX_BODY_BYTES:
        raise InvalidEntryError(f"entry {e.name!r}: body is {len(body)} bytes, the limit is {L.MAX_BODY_BYTES}")
    head = bytes([kind, flags | mflag]) + encode_varint(len(name)) + encode_varint(len(compact)) + encode_varint(len(body))
    return head + name + compact + body, meta


def encode_archive_v2(entries) -> tuple[bytes, int]:
    """(file bytes, header size) of a canonical 2.0 file."""
    entries = list(entries)
    if len(entries) > L.MAX_ENTRIES:
        raise InvalidEntryError(f"{len(entries)} entries, the limit is {L.MAX_ENTRIES}")
    table = model_table(entries)
    index = {mid: i for i, (mid, _) in enumerate(table)}
    records, metas = [], []
    decoded = 0
    for e in entries:
        rec, meta = encode_record(e, index)
        records.append(rec)
        if meta is not None:
            metas.append(meta)
        decoded += decoded_size(e)
    head = header_bytes(table, metas, len(entries))
    crc = zlib.crc32(head)
    parts = [head, _U32.pack(crc)]
    total = len(head) + L.CHECK_SIZE
    for rec in records:
        crc = zlib.crc32(rec, crc)
        parts += [rec, _U32.pack(crc)]
        total += len(rec) + L.CHECK_SIZE
    if total > L.MAX_FILE_SIZE:
        raise InvalidEntryError(f"archive would be {total} bytes, the limit is {L.MAX_FILE_SIZE}")
    if decoded > L.MAX_DECODED_TOTAL:
        raise InvalidEntryError(f"archive would decode to {decoded} bytes, the limit is {L.MAX_DECODED_TOTAL}")
    return b"".join(parts), len(head) + L.CHECK_SIZE


def encode_archive(entries) -> bytes:
    """A canonical format 2.0 file of ``entries`` (what brdfz writes)."""
    return encode_archive_v2(entries)[0]


def encode_entry(entry) -> bytes:
    """The 2.0 entry record without its Entry_Check (in an archive whose model table starts with the
    entry's model; JSON metadata goes to the file header's metadata block, not here)."""
    models = {entry.model_id: 0} if isinstance(entry, LatentEntry) else {}
    return encode_record(entry, models)[0]


def entry_size(entry) -> int:
    """Bytes the entry's record takes in a 2.0 archive (header, name, compact metadata, body, check);
    shared header costs (model table, metadata block) are in :mod:`brdfz.archive.sizes`."""
    return len(encode_entry(entry)) + L.CHECK_SIZE


def header_bytes(table, metas, n_entries: int) -> bytes:
    """The 2.0 file header without its Header_Check: fixed part, counts, model table, metadata block."""
    block, flags = b"", 0
    if metas:
        try:
            raw = encode_metadata_list(metas)
        except SchemaViolation as e:
            raise InvalidEntryError(f"invalid metadata: {e}") from None
        if len(raw) > L.MAX_LIBRARY_METADATA_BYTES:
            raise InvalidEntryError(f"the metadata block is {len(raw)} bytes, the limit is {L.MAX_LIBRARY_METADATA_BYTES}")
        packed = compress(raw)
        block, flags = (packed, L.V2_HEADER_FLAG_METADATA_ZSTD) if len(packed) < len(raw) else (raw, 0)
    if len(table) > L.MAX_MODELS:
        raise InvalidEntryError(f"{len(table)} models, the limit is {L.MAX_MODELS}")
    out = [L.MAGIC, bytes([2, 0, flags]), encode_varint(n_entries), encode_varint(len(table)),
           encode_varint(len(block))]
    for mid, name in table:
        raw_name = name.encode("utf-8")
        out += [mid, bytes([len(raw_name)]), raw_name]
    out.append(block)
    return b"".join(out)


# ------------------------------------------------------------------------------------ reading


def _varint(mv, pos: int, what: str, where: str) -> tuple[int, int]:
    try:
        return decode_varint(mv, pos)
    except VarintError as e:
        if e.truncated:
            raise TruncatedError(f"truncated: {where}: the file ends inside {what}", offset=len(mv)) from None
        raise InvalidFieldError(f"{where}: {what}: {e}", offset=pos) from None


def decode_v2(mv: memoryview) -> Decoded:
    n = len(mv)
    minor = mv[9]
    if n < L.V2_MIN_HEADER_SIZE:
        raise TruncatedError(f"truncated file header ({n} bytes, a 2.0 header has at least {L.V2_MIN_HEADER_SIZE})", offset=n)
    hflags = mv[10]
    where = "file header"
    count, p = _varint(mv, 11, "Entry_Count", where)
    n_models, p = _varint(mv, p, "Model_Count", where)
    mlen, p = _varint(mv, p, "Metadata_Length", where)
    if n_models * (L.MODEL_ID_SIZE + 1) > n - p:
        raise TruncatedError(f"truncated file header: {n_models} models do not fit in the file", offset=n)
    spans = []
    for i in range(n_models):
        if n - p < L.MODEL_ID_SIZE + 1:
            raise TruncatedError(f"truncated file header: model #{i} of the model table", offset=n)
        nlen = mv[p + L.MODEL_ID_SIZE]
        spans.append((p, nlen))
        p += L.MODEL_ID_SIZE + 1 + nlen
    block_at = p
    p += mlen
    if p + L.CHECK_SIZE > n:
        raise TruncatedError(f"truncated file header: it needs {p + L.CHECK_SIZE} bytes, the file has {n}", offset=n)
    crc = zlib.crc32(mv[:p])
    if _U32.unpack_from(mv, p)[0] != crc:
        raise ChecksumError("file header checksum mismatch (corrupt file)", offset=p)
    header_size = p + L.CHECK_SIZE
    if hflags & L.V2_HEADER_FLAGS_RESERVED:
        raise ReservedBitError(f"reserved bit set in the file header flags (0x{hflags:02x})", offset=10)
    if count > L.MAX_ENTRIES:
        raise LimitError(f"entry count {count} exceeds the limit {L.MAX_ENTRIES}", offset=11)
    if n_models > L.MAX_MODELS:
        raise LimitError(f"model count {n_models} exceeds the limit {L.MAX_MODELS}")
    if mlen > L.MAX_LIBRARY_METADATA_BYTES:
        raise LimitError(f"Metadata_Length {mlen} exceeds the limit {L.MAX_LIBRARY_METADATA_BYTES}")
    if count * L.V2_MIN_ENTRY_SIZE > n - header_size:
        raise TruncatedError(
            f"truncated: the header declares {count} entries, {n - header_size} bytes cannot hold them", offset=n)
    models, seen = [], set()
    for i, (at, nlen) in enumerate(spans):
        mid = bytes(mv[at:at + L.MODEL_ID_SIZE])
        raw = bytes(mv[at + L.MODEL_ID_SIZE + 1:at + L.MODEL_ID_SIZE + 1 + nlen])
        try:
            name = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InvalidFieldError(f"model table #{i}: invalid model name: not valid UTF-8", offset=at) from None
        why = text_problem(name, L.MAX_MODEL_NAME_BYTES) if name else None
        if why:
            raise InvalidFieldError(f"model table #{i}: invalid model name {name!r}: {why}", offset=at)
        if mid in seen:
            raise InvalidFieldError(f"model table #{i}: duplicate model ID {mid.hex()}", offset=at)
        seen.add(mid)
        models.append((mid, name))
    block = mv[block_at:block_at + mlen]
    block_frame = None
    if hflags & L.V2_HEADER_FLAG_METADATA_ZSTD:
        if mlen == 0:
            raise MetadataError("invalid metadata: Metadata_Zstd is set but Metadata_Length is 0")
        block_frame = frame_header(block, "metadata block", L.MAX_LIBRARY_METADATA_BYTES, "file header")

    # ---- pass 1: entry records
    records: list[Record] = []
    names: set[str] = set()
    n_json = 0
    pos = header_size
    for i in range(count):
        where = f"entry #{i} (byte {pos})"
        if n - pos < 5:
            raise TruncatedError(f"truncated: {where}: entry header needs at least 5 bytes, {n - pos} left", offset=n)
        kind, eflags = mv[pos], mv[pos + 1]
        nlen, p = _varint(mv, pos + 2, "Name_Length", where)
        clen, p = _varint(mv, p, "Metadata_Length", where)
        blen, p = _varint(mv, p, "Body_Length", where)
        if not 1 <= nlen <= L.MAX_NAME_BYTES:
            raise InvalidFieldError(f"{where}: invalid entry name: Name_Length is {nlen} (1 to {L.MAX_NAME_BYTES})",
                                    offset=pos + 2)
        if clen > L.MAX_COMPACT_METADATA_BYTES:
            raise LimitError(f"{where}: Metadata_Length {clen} exceeds the limit {L.MAX_COMPACT_METADATA_BYTES}")
        if blen > L.MAX_BODY_BYTES:
            raise LimitError(f"{where}: Body_Length {blen} exceeds the limit {L.MAX_BODY_BYTES}")
        end = p + nlen + clen + blen
        if end + L.CHECK_SIZE > n:
            raise TruncatedError(f"truncated: {where} needs {end + L.CHECK_SIZE - pos} bytes, {n - pos} left", offset=n)
        crc = zlib.crc32(mv[pos:end], crc)
        if _U32.unpack_from(mv, end)[0] != crc:
            raise ChecksumError(f"{where}: entry checksum mismatch (corrupt file)", offset=end)
        if eflags & L.V2_ENTRY_FLAGS_RESERVED:
            raise ReservedBitError(f"{where}: reserved bit set in the entry flags (0x{eflags:02x})", offset=pos + 1)
        name = read_entry_name(mv, p, nlen, where, names)
        p += nlen
        rec = Record(i, pos, kind, eflags, name, mv[p:p + clen], mv[p + clen:end])
        compact, is_json = eflags & L.V2_FLAG_COMPACT_METADATA, eflags & L.V2_FLAG_JSON_METADATA
        if compact and is_json:
            raise MetadataError(f"{rec.where}: invalid metadata: both the compact and the JSON metadata flags are set")
        if bool(compact) != bool(clen):
            raise MetadataError(f"{rec.where}: invalid metadata: Metadata_Length is {clen} but the compact "
                                f"metadata flag is {'set' if compact else 'clear'}")
        rec.meta_of = _compact_plan(rec) if compact else (lambda outs: {})
        rec.json_slot = n_json if is_json else None
        n_json += bool(is_json)
        plan_body(rec, 2, plan_latent=lambda r: _plan_latent(r, models))
        records.append(rec)
        pos = end + L.CHECK_SIZE
    if pos != n:
        raise TrailingDataError(f"{n - pos} trailing bytes after the last entry (byte {pos})", offset=pos)

    decoded = sum(f.size for r in records for f in r.frames) + (block_frame.size if block_frame else 0)
    if decoded > L.MAX_DECODED_TOTAL:
        raise LimitError(f"zstd frames declare {decoded} bytes in all, the limit is {L.MAX_DECODED_TOTAL}")

    # ---- pass 2: the metadata block, then each entry's contents
    metas: list = []
    if mlen:
        raw = decompress(block_frame, "file header") if block_frame else bytes(block)
        try:
            metas = decode_metadata_list(raw)
        except SchemaViolation as e:
            raise MetadataError(f"file header: invalid metadata block: {e}") from None
    if len(metas) != n_json:
        raise MetadataError(f"file header: invalid metadata block: it holds {len(metas)} objects, "
                            f"{n_json} entries take theirs from it")
    entries, skipped, sizes, hashes = [], [], [], {}
    for r in records:
        meta = r.meta_of(()) if r.json_slot is None else metas[r.json_slot]  # compact: no frames
        outs = [decompress(f, r.where) for f in r.frames]
        entry = r.build(outs, {})
        entry.metadata = meta
        if isinstance(entry, ModelEntry):
            if entry.sha256 in hashes:
                raise InvalidFieldError(
                    f"{r.where}: duplicate embedded model (same SHA-256 as {hashes[entry.sha256]!r})", offset=r.offset)
            hashes[entry.sha256] = entry.name
        if isinstance(entry, UnknownEntry):
            skipped.append((r.index, r.name, r.kind))
        entries.append(entry)
        sizes.append(len(r.body) + len(r.meta) + len(r.name.encode()) + L.CHECK_SIZE + 2
                     + sum(len(encode_varint(v)) for v in (len(r.name.encode()), len(r.meta), len(r.body))))
    return Decoded((2, minor), entries, skipped, sizes, header_size)


def _compact_plan(rec: Record):
    raw = bytes(rec.meta)

    def meta_of(outs):
        try:
            return decode_compact(raw)
        except SchemaViolation as e:
            raise MetadataError(f"{rec.where}: invalid compact metadata: {e}") from None

    return meta_of


def _plan_latent(rec: Record, models) -> None:
    body, where = rec.body, rec.where
    if len(body) < 3:
        raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes, at least 3)")
    index, p = _varint(body, 0, "Model_Index", where)
    if index >= len(models):
        raise InvalidFieldError(f"{where}: latent model index {index} is not in the model table ({len(models)} models)")
    if len(body) < p + 2:
        raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes)")
    d, code = body[p], body[p + 1]
    if not 1 <= d <= L.MAX_LATENT_DIM:
        raise InvalidFieldError(f"{where}: invalid latent dimension {d} (1 to {L.MAX_LATENT_DIM})")
    if code not in L.LATENT_DTYPE_NAMES:
        raise InvalidFieldError(f"{where}: unknown latent dtype code {code}")
    dtype = L.LATENT_DTYPE_NAMES[code]
    p += 2
    need = p + d * L.LATENT_DTYPE_SIZES[dtype]
    if len(body) < need:
        raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes, fields need {need})")
    z = np.frombuffer(body, dtype="<f4" if dtype == "float32" else "<f2", count=d, offset=p).astype(np.float32)
    if not np.all(np.isfinite(z)):
        raise InvalidFieldError(f"{where}: latent holds a non-finite value (NaN or infinity)")
    correction, residual = None, None
    if len(body) > need:
        if len(body) < need + 2:
            raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes: a correction "
                                    "block needs at least 2)")
        ckind, ccount = body[need], body[need + 1]
        if ckind not in STORED_CORRECTION_SIZES:
            raise InvalidFieldError(f"{where}: unknown latent correction kind {ckind} (cannot decode the entry)")
        if ccount != STORED_CORRECTION_SIZES[ckind]:
            raise InvalidFieldError(f"{where}: latent correction kind {ckind} has {ccount} values, it needs "
                                    f"{STORED_CORRECTION_SIZES[ckind]}")
        end = need + 2 + 2 * ccount
        if len(body) < end or (len(body) != end and not ckind & CORRECTION_RESIDUAL):
            raise InvalidFieldError(f"{where}: latent body size mismatch ({len(body)} bytes, fields need {end})")
        values = np.frombuffer(body, dtype="<f2", count=ccount, offset=need + 2).astype(np.float32)
        if not np.all(np.isfinite(values)):
            raise InvalidFieldError(f"{where}: latent correction holds a non-finite value (NaN or infinity)")
        if ckind & ~CORRECTION_RESIDUAL:
            correction = (ckind & ~CORRECTION_RESIDUAL, values)
        if ckind & CORRECTION_RESIDUAL:
            residual = plan_mainnet_fields(rec, body[end:], 2, "residual")
    mid, mname = models[index]

    def build_latent(outs, meta):
        res = None
        if residual is not None:
            widths, rdtype, layers, payload = residual(outs)
            res = MainnetEntry(rec.name, layers, rdtype, None, _payload=payload)
        return LatentEntry(rec.name, z, mid, mname, meta, dtype=dtype, correction=correction, residual=res)

    rec.build = build_latent
