"""An entry as the bytes of one output file (what ``brdfz decode --format`` writes): from its decoded
table a MERL ``.binary``, a float32 ``.npy`` of f_r, or an EXR mosaic of theta_h x theta_d slices for
viewing; from the entry itself the renderer formats, which sample it on their own grids (MDL
``.mbsdf``, ``brdfz.formats.mbsdf``).

Below the command layer so that the decode workers (``brdfz.batch``) and the command share it:
both call :func:`entry_bytes`."""

from __future__ import annotations

import io

import numpy as np

from ..errors import BrdfzError

# format -> the extension of its files
OUTPUT_FORMATS = {"binary": ".binary", "npy": ".npy", "exr": ".exr", "mbsdf": ".mbsdf", "bsdf": ".bsdf"}


def output_extension(fmt: str, spectral: bool = False, path: str | None = None) -> str:
    """The file extension of ``fmt`` (an RGL spectral file is NAME_spec.bsdf, as RGL names them);
    an unknown format is a :class:`BrdfzError` naming ``path``."""
    if fmt not in OUTPUT_FORMATS:
        raise BrdfzError(f"unknown output format {fmt!r} (one of {', '.join(OUTPUT_FORMATS)})", path)
    return "_spec.bsdf" if fmt == "bsdf" and spectral else OUTPUT_FORMATS[fmt]


def entry_bytes(entry, fmt: str, model: str | None = None, progress=None, options: dict | None = None) -> bytes:
    """The output file of ``entry`` (a :class:`brdfz.api.Entry`) in ``fmt``; ``model`` and ``progress``
    as for ``Entry.merl_table`` (a latent entry's decoder copy, a callable counting decoded bins);
    ``options``: the format's own settings (bsdf: ``spectral``, ``resolution``)."""
    if fmt == "bsdf":  # RGL adaptive parameterization, brdfz.formats.rgl_write
        from .rgl_write import entry_rgl_bytes, parse_resolution

        opts = options or {}
        return entry_rgl_bytes(entry, parse_resolution(opts.get("resolution")), spectral=bool(opts.get("spectral")),
                               model=model, progress=progress)
    if fmt == "mbsdf":
        from .mbsdf import entry_mbsdf_bytes

        return entry_mbsdf_bytes(entry, model=model, progress=progress)
    return table_bytes(entry.merl_table(model=model, progress=progress), fmt)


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
