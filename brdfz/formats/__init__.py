"""Formats in: MERL ``.binary``, RGL ``.bsdf`` and MDL ``.mbsdf`` readers (and the MERL and MDL writers)."""

from __future__ import annotations

import os

from ..brdf import MerlTable, Observations
from ..errors import FormatError, UnsupportedError


def sniff_format(path: str, head: bytes) -> str:
    """'merl', 'rgl', 'mbsdf' or 'samples' from the first bytes (and the extension as a tie-breaker)."""
    if head.startswith(b"tensor_file\0"):
        return "rgl"
    from .samples import is_samples_file

    if is_samples_file(path, head):
        return "samples"  # a CSV / NPZ / JSON sample list (docs/samples.md)
    if head.startswith(b"NVIDIA ARC MBSDF") or path.lower().endswith(".mbsdf"):
        return "mbsdf"  # an .mbsdf without its magic line is reported as such, not as a bad MERL table
    if path.lower().endswith(".binary") or len(head) >= 12:
        return "merl"
    raise FormatError("unrecognized input format (expected MERL .binary, RGL .bsdf or MDL .mbsdf)", path)


def load_observations(path: str, data: bytes | None = None) -> Observations:
    """Any supported input -> observations at its own sampling pattern (no resampling)."""
    from . import mbsdf, merl, rgl

    if data is None:
        with open(path, "rb") as f:
            data = f.read()
    kind = sniff_format(path, data[:16])
    name = os.path.splitext(os.path.basename(path))[0] if path != "-" else "stdin"
    if kind == "samples":
        from .samples import read_samples

        obs = read_samples(path, data)
    elif kind == "rgl":
        obs = rgl.RglBsdf.from_bytes(data, path=path).observations()
    elif kind == "mbsdf":
        obs = mbsdf.parse_mbsdf(data, path=path).observations()
    else:
        obs = merl.parse_merl(data, path=path).to_observations()
    obs.name = name
    return obs


__all__ = ["MerlTable", "Observations", "FormatError", "UnsupportedError", "load_observations", "sniff_format"]
