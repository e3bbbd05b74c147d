"""MERL ``.binary`` (Matusik et al. 2003): int32 dims (90, 90, 180), then 3 x 1,458,000 float64,
channel-major (all R, then G, then B), little-endian. Stored value x channel scale = f_r.
"""

from __future__ import annotations

import numpy as np

from ..brdf import MERL_SHAPE, MERL_SIZE, MerlTable
from ..errors import FormatError
from ..fileio import atomic_output

HEADER_BYTES = 12
FILE_BYTES = HEADER_BYTES + 3 * MERL_SIZE * 8  # 34,992,012


def parse_merl(data: bytes, path: str = "<bytes>", name: str = "") -> MerlTable:
    if len(data) < HEADER_BYTES:
        raise FormatError(f"truncated MERL file: {len(data)} bytes, header needs {HEADER_BYTES}", path)
    dims = tuple(int(x) for x in np.frombuffer(data, dtype="<i4", count=3))
    if dims != MERL_SHAPE:
        raise FormatError(f"MERL dimensions {dims} are not {MERL_SHAPE}", path)
    if len(data) != FILE_BYTES:
        what = "truncated" if len(data) < FILE_BYTES else "trailing data in"
        raise FormatError(f"{what} MERL file: {len(data)} bytes, expected {FILE_BYTES}", path)
    body = np.frombuffer(data, dtype="<f8", offset=HEADER_BYTES).reshape(3, *MERL_SHAPE)
    if not np.all(np.isfinite(body)):
        bad = int(np.count_nonzero(~np.isfinite(body)))
        raise FormatError(f"MERL file holds {bad} NaN/inf values", path)
    stored = np.ascontiguousarray(np.moveaxis(body, 0, -1)).astype(np.float64)
    return MerlTable(stored, name=name)


def read_merl(path: str) -> MerlTable:
    import os

    try:
        with open(path, "rb") as f:
            data = f.read(FILE_BYTES + 1)
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None
    return parse_merl(data, path=path, name=os.path.splitext(os.path.basename(path))[0])


def merl_bytes(table: MerlTable) -> bytes:
    header = np.array(MERL_SHAPE, dtype="<i4").tobytes()
    body = np.ascontiguousarray(np.moveaxis(table.stored, -1, 0), dtype="<f8").tobytes()
    return header + body


def write_merl(table: MerlTable, path: str, force: bool = False) -> None:
    with atomic_output(path, force=force) as f:
        f.write(merl_bytes(table))
