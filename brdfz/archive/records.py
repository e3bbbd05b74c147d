"""What the 1.x and 2.x readers and writers share (spec/FORMAT.md): the entry record being decoded,
the decoded file, and the bodies both versions lay out alike (mainNet, embedded model, unknown
optional kinds; the 1.x latent). The version-specific parts live in v1.py and v2.py (the dispatch on
Version_Major in container.py); both import this module, neither imports the other.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from . import layout as L
from .entries import (
    LatentEntry, MainnetEntry, ModelEntry, UnknownEntry, name_problem, text_problem, widths_problem,
)
from .errors import InvalidEntryError, InvalidFieldError, LimitError, ModelHashError, UnknownKindError
from .frames import compress, frame_header
from .metadata import encode_metadata
from .weights import decode_weights, payload_size

_U16 = struct.Struct("<H")
MAX_PAYLOAD = 4 * L.MAX_PARAMS + 8 * L.MAX_LAYERS  # the largest mainNet payload (float32)


def encode_body(entry) -> tuple[int, int, bytes]:
    """(kind code, flags, body) of one entry."""
    if isinstance(entry, LatentEntry):
        if (len(entry.model_hash) != 32 or not entry.model_name or entry.correction is not None
                or entry.residual is not None):
            raise InvalidEntryError(f"entry {entry.name!r}: format 1.0 needs the model's full SHA-256 and "
                                    "name, and has no correction block or residual network")
        mname = entry.model_name.encode("utf-8")
        body = (
            bytes([entry.dim, len(mname)]) + entry.model_hash + mname + entry.z.astype("<f4").tobytes()
        )
        return L.KIND_LATENT, 0, body
    if isinstance(entry, MainnetEntry):
        return L.KIND_MAINNET, 0, mainnet_body(entry)
    if isinstance(entry, ModelEntry):
        if entry._frame is None:
            entry._frame = compress(entry.onnx_bytes)
        return L.KIND_MODEL, 0, bytes([L.MODEL_FORMAT_ONNX]) + entry.sha256 + entry._frame
    if isinstance(entry, UnknownEntry):
        return entry.kind_code, L.FLAG_OPTIONAL, entry.body
    raise InvalidEntryError(f"not an archive entry: {entry!r}")


def decoded_size(e) -> int:
    n = len(encode_metadata(e.metadata))  # an upper bound of the metadata frame's content
    if isinstance(e, MainnetEntry):
        n += len(e.quantized_bytes)
    elif isinstance(e, LatentEntry) and e.residual is not None:
        n += len(e.residual.quantized_bytes)
    elif isinstance(e, ModelEntry):
        n += len(e.onnx_bytes)
    return n


@dataclass
class Record:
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


def mainnet_body(entry) -> bytes:
    """A mainNet's fields as stored (kind 2 bodies, latent residual blocks): Arch, Dtype,
    Layer_Count, Widths, then the payload as one zstd frame."""
    head = bytes([L.MAINNET_ARCH_V1, L.DTYPE_CODES[entry.dtype], len(entry.widths) - 1])
    head += b"".join(_U16.pack(w) for w in entry.widths)
    return head + compress(entry.quantized_bytes)


def plan_mainnet_fields(rec: Record, body, major: int, what: str):
    """Pass 1 of a mainNet's fields at the start of ``body`` (filling it: the payload frame ends it):
    checks them, queues the payload frame, and returns ``weights(outs)`` -> (widths, dtype, float32
    layers, payload bytes) for pass 2. ``what`` names the field in errors ("mainnet", "residual")."""
    where = rec.where
    if len(body) < 3:
        raise InvalidFieldError(f"{where}: {what} body size mismatch ({len(body)} bytes)")
    arch, code, nl = body[0], body[1], body[2]
    if arch != L.MAINNET_ARCH_V1:
        raise InvalidFieldError(f"{where}: unsupported {what} architecture {arch}")
    if code not in L.DTYPE_NAMES or (major == 1 and code not in L.V1_DTYPE_CODES):
        raise InvalidFieldError(f"{where}: unknown {what} dtype code {code}")
    dtype = L.DTYPE_NAMES[code]
    if not 1 <= nl <= L.MAX_LAYERS:
        raise InvalidFieldError(f"{where}: invalid {what} layer count {nl} (1 to {L.MAX_LAYERS})")
    head = 3 + 2 * (nl + 1)
    if len(body) < head:
        raise InvalidFieldError(f"{where}: {what} body size mismatch ({len(body)} bytes, widths need {head})")
    widths = tuple(_U16.unpack_from(body, 3 + 2 * j)[0] for j in range(nl + 1))
    why = widths_problem(widths)
    if why:
        cls = LimitError if "limit" in why else InvalidFieldError
        raise cls(f"{where}: invalid {what} widths: {why}")
    need = payload_size(widths, dtype)
    rec.frames.append(frame_header(body[head:], f"{what} payload", MAX_PAYLOAD, where, expected=need))
    slot = len(rec.frames) - 1

    def weights(outs):
        try:
            layers = decode_weights(outs[slot], widths, dtype)
        except ValueError as e:
            raise InvalidFieldError(f"{where}: invalid {what} weights: {e}") from None
        return widths, dtype, layers, bytes(outs[slot])

    return weights


def plan_body(rec: Record, major: int, plan_latent=None) -> None:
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
        weights = plan_mainnet_fields(rec, body, major, "mainnet")

        def build_mainnet(outs, m):
            widths, dtype, layers, payload = weights(outs)
            try:
                return MainnetEntry(rec.name, layers, dtype, m, _payload=payload)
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
