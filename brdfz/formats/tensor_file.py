"""The ``tensor_file`` container of RGL ``.bsdf`` files (and of Mitsuba's tensor files), little-endian::

    char[12] "tensor_file\\0", u8 major (1), u8 minor (0), u32 n_fields, then per field
    u16 name_length, name, u16 ndim, u8 dtype, u64 offset (from the start of the file), u64 shape[ndim]

with each field's data stored C-order at its offset. ``parse_tensor_file`` checks every count and
length against the bytes that are actually there *before* using it, so a hostile header fails with
a one-line ``FormatError`` and never makes us allocate more than the file itself (fields are
``np.frombuffer`` views into the input).
"""

from __future__ import annotations

import struct

import numpy as np

from ..errors import FormatError

MAGIC = b"tensor_file\0"
HEADER_BYTES = 12 + 2 + 4
MIN_FIELD_BYTES = 2 + 2 + 1 + 8  # empty name, ndim = 0
MAX_NDIM = 8

# dtype code -> numpy little-endian dtype
DTYPES = {
    1: np.dtype("u1"), 2: np.dtype("i1"), 3: np.dtype("<u2"), 4: np.dtype("<i2"),
    5: np.dtype("<u4"), 6: np.dtype("<i4"), 7: np.dtype("<u8"), 8: np.dtype("<i8"),
    9: np.dtype("<f2"), 10: np.dtype("<f4"), 11: np.dtype("<f8"),
}


def parse_tensor_file(data: bytes, path: str = "<bytes>") -> dict:
    """Parse a ``tensor_file`` container: ``{name: np.ndarray}`` (read-only views into ``data``)."""
    buf = memoryview(data).cast("B") if not isinstance(data, (bytes, bytearray)) else data
    size = len(buf)
    if size < HEADER_BYTES:
        if bytes(buf[:len(MAGIC)]) != MAGIC[:min(size, len(MAGIC))]:
            raise FormatError("not an RGL tensor file (bad magic)", path)
        raise FormatError(f"truncated tensor file header: {size} bytes, need at least {HEADER_BYTES}", path)
    if bytes(buf[:12]) != MAGIC:
        raise FormatError("not an RGL tensor file (bad magic, expected 'tensor_file\\0')", path)
    major, minor, n_fields = struct.unpack_from("<BBI", buf, 12)
    if (major, minor) != (1, 0):
        raise FormatError(f"unsupported tensor file version {major}.{minor} (expected 1.0)", path)
    pos = HEADER_BYTES
    if n_fields * MIN_FIELD_BYTES > size - pos:
        raise FormatError(
            f"field count {n_fields} does not fit in the file ({size - pos} header bytes left)", path
        )

    def need(n: int, what: str, index: int):
        if n > size - pos:
            raise FormatError(f"truncated tensor file header in field #{index} ({what})", path)

    specs = []
    names = set()
    for index in range(n_fields):
        need(2, "name length", index)
        (name_len,) = struct.unpack_from("<H", buf, pos)
        pos += 2
        need(name_len, "name", index)
        raw_name = bytes(buf[pos:pos + name_len])
        pos += name_len
        try:
            name = raw_name.decode("utf-8")
        except UnicodeDecodeError:
            raise FormatError(f"field #{index} has a name that is not UTF-8", path) from None
        if not name or not name.isprintable():
            raise FormatError(f"field #{index} has an empty or unprintable name", path)
        label = f"field {name!r}"
        need(2 + 1 + 8, f"{label} header", index)
        ndim, code, offset = struct.unpack_from("<HBQ", buf, pos)
        pos += 11
        if ndim > MAX_NDIM:
            raise FormatError(f"{label} has ndim {ndim} (at most {MAX_NDIM} supported)", path)
        need(8 * ndim, f"{label} shape", index)
        shape = tuple(int(s) for s in struct.unpack_from(f"<{ndim}Q", buf, pos))
        pos += 8 * ndim
        if code not in DTYPES:
            raise FormatError(f"{label} has unknown dtype code {code}", path)
        if name in names:
            raise FormatError(f"duplicate field {name!r}", path)
        names.add(name)
        if offset > size:
            raise FormatError(f"{label} offset {offset} is past the end of the file ({size} bytes)", path)
        if any(s > size for s in shape):
            raise FormatError(f"{label} shape {shape} is larger than the file", path)
        count = 1
        for s in shape:  # Python ints: no overflow
            count *= s
        nbytes = count * DTYPES[code].itemsize
        if nbytes > size - offset:
            raise FormatError(
                f"{label} (shape {shape}, {nbytes} bytes at offset {offset}) extends past the end "
                f"of the file ({size} bytes)", path,
            )
        specs.append((name, code, offset, shape, count, nbytes))

    fields = {}
    for name, code, offset, shape, count, nbytes in specs:
        if nbytes and offset < pos:
            raise FormatError(f"field {name!r} data (offset {offset}) overlaps the header ({pos} bytes)", path)
        arr = np.frombuffer(buf, dtype=DTYPES[code], count=count, offset=offset).reshape(shape)
        if arr.flags.writeable:
            arr.flags.writeable = False
        fields[name] = arr
    return fields


_CODES = {np.dtype(v).newbyteorder("<") if np.dtype(v).itemsize > 1 else np.dtype(v): k for k, v in DTYPES.items()}


def tensor_file_bytes(fields: dict) -> bytes:
    """The ``tensor_file`` container of ``fields`` ({name: array}, in that order): the inverse of
    ``parse_tensor_file``. Arrays are written little-endian, C-order, each at an offset aligned to
    8 bytes (readers take the offsets from the header, so the padding is free)."""
    arrays = []
    for name, value in fields.items():
        arr = np.ascontiguousarray(value)
        dt = arr.dtype.newbyteorder("<") if arr.dtype.itemsize > 1 else arr.dtype
        if dt not in _CODES:
            raise ValueError(f"field {name!r}: dtype {arr.dtype} has no tensor_file code")
        if arr.ndim > MAX_NDIM:
            raise ValueError(f"field {name!r} has {arr.ndim} dimensions (at most {MAX_NDIM})")
        raw = name.encode("utf-8")
        if not raw or len(raw) > 0xFFFF:
            raise ValueError(f"field name {name!r} must be 1 to 65535 bytes")
        arrays.append((raw, _CODES[dt], arr.astype(dt, copy=False)))
    header = HEADER_BYTES + sum(2 + len(raw) + 2 + 1 + 8 + 8 * a.ndim for raw, _, a in arrays)
    offsets, pos = [], header
    for _, _, a in arrays:
        pos = (pos + 7) & ~7
        offsets.append(pos)
        pos += a.nbytes
    out = bytearray(pos)
    out[:HEADER_BYTES] = MAGIC + struct.pack("<BBI", 1, 0, len(arrays))
    p = HEADER_BYTES
    for (raw, code, a), off in zip(arrays, offsets):
        entry = struct.pack("<H", len(raw)) + raw + struct.pack("<HBQ", a.ndim, code, off) \
            + struct.pack(f"<{a.ndim}Q", *a.shape)
        out[p:p + len(entry)] = entry
        p += len(entry)
        out[off:off + a.nbytes] = a.tobytes()
    return bytes(out)
