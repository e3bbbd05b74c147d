"""A decoded table as the bytes of one output file: a MERL ``.binary``, a float32 ``.npy`` of f_r, or
an EXR mosaic of theta_h x theta_d slices for viewing (what ``brdfz decode --format`` writes).

Below the command layer so that the decode workers (``brdfz.batch``) and the command share it."""

from __future__ import annotations

import io

import numpy as np


def table_bytes(table, fmt: str) -> bytes:
    if fmt == "binary":
        from .merl import merl_bytes

        return merl_bytes(table)
    if fmt == "npy":
        buf = io.BytesIO()
        np.save(buf, table.rgb.astype(np.float32))
        return buf.getvalue()
    from ..bench.exr import exr_bytes

    # 180 phi_d slices of (theta_h rows x theta_d columns), tiled 15 across and 12 down.
    rgb = np.nan_to_num(table.rgb, nan=0.0).astype(np.float32)
    tiles = rgb.transpose(2, 0, 1, 3).reshape(12, 15, 90, 90, 3)
    return exr_bytes(np.ascontiguousarray(tiles.transpose(0, 2, 1, 3, 4).reshape(12 * 90, 15 * 90, 3)))
