"""OpenEXR I/O for linear RGB images (OpenEXR 3.x python API).

Pitfalls handled here: OpenEXR 3.x merges R, G, B into a single "RGB" array by default (we read
channels separately and stack them by name, so the order never depends on the file's channel
order); writing a non-contiguous array silently scrambles pixels (we always pass contiguous float32).
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from ..errors import FormatError
from ..fileio import atomic_output


def read_exr(path: str) -> np.ndarray:
    """(H, W, 3) float32 linear RGB. Luminance-only files are replicated to three channels."""
    try:
        import OpenEXR
    except ImportError as e:  # pragma: no cover - OpenEXR is a hard dependency
        raise FormatError(f"OpenEXR python module not available ({e})", path) from None
    if not os.path.isfile(path):
        raise FormatError("no such file", path)
    try:
        with OpenEXR.File(path, separate_channels=True) as f:
            channels = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    except Exception as e:  # OpenEXR raises bare RuntimeError/IOError on corrupt input
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise FormatError(f"not a readable OpenEXR file ({msg})", path) from None
    # Channels may carry a layer prefix ("diffuse.R"): match on the last component.
    by_suffix = {}
    for name, arr in channels.items():
        by_suffix.setdefault(name.rsplit(".", 1)[-1].upper(), arr)
    if all(c in by_suffix for c in "RGB"):
        planes = [by_suffix[c] for c in "RGB"]
    elif "Y" in by_suffix:
        planes = [by_suffix["Y"]] * 3
    else:
        raise FormatError(f"EXR has no R, G, B (or Y) channels: {sorted(channels)}", path)
    shapes = {p.shape for p in planes}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise FormatError("EXR channels have different sizes (subsampled channels are not supported)", path)
    img = np.stack([np.asarray(p, dtype=np.float32) for p in planes], axis=-1)
    if img.shape[0] < 2 or img.shape[1] < 2:
        raise FormatError(f"EXR image too small: {img.shape[1]}x{img.shape[0]}", path)
    if not np.all(np.isfinite(img)):
        raise FormatError("EXR holds NaN or infinite pixels", path)
    return img


def exr_bytes(img: np.ndarray) -> bytes:
    """Encode (H, W, 3) linear RGB as a float32 ZIP-compressed scanline EXR."""
    import OpenEXR

    img = np.asarray(img)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got {img.shape}")
    channels = {c: np.ascontiguousarray(img[..., i], dtype=np.float32) for i, c in enumerate("RGB")}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with tempfile.TemporaryDirectory(prefix="brdfz-exr-") as tmp:
        p = os.path.join(tmp, "img.exr")
        with OpenEXR.File(header, channels) as f:
            f.write(p)
        with open(p, "rb") as fh:
            return fh.read()


def write_exr(path: str, img: np.ndarray, force: bool = False) -> None:
    data = exr_bytes(img)
    with atomic_output(path, force=force) as f:
        f.write(data)
