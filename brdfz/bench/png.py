"""PNG previews without Pillow: 8-bit RGB written with zlib + struct; tone mapping and error maps."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from ..fileio import atomic_output


def png_bytes(rgb8: np.ndarray) -> bytes:
    """Encode an (H, W, 3) uint8 image as PNG (filter 0 on every row)."""
    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    if rgb8.ndim != 3 or rgb8.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) uint8, got {rgb8.shape}")
    h, w, _ = rgb8.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb8.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def write_png(path: str, rgb8: np.ndarray, force: bool = False) -> None:
    with atomic_output(path, force=force) as f:
        f.write(png_bytes(rgb8))


def read_png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG header (used by tests)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    return struct.unpack(">II", data[16:24])


def _srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def tonemap(img: np.ndarray, exposure: float) -> np.ndarray:
    """Linear HDR -> uint8 sRGB: scale by ``exposure``, Reinhard x/(1+x) on each channel, gamma."""
    x = np.nan_to_num(np.asarray(img, dtype=np.float64)) * exposure
    x = np.clip(x, 0, None)
    return np.round(_srgb(x / (1.0 + x) * 1.6) * 255).astype(np.uint8)


def auto_exposure(reference: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Exposure that maps the reference's mean luminance (over ``mask``) to 0.35."""
    lum = np.asarray(reference, dtype=np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    vals = lum[mask] if mask is not None else lum.ravel()
    m = float(np.mean(vals)) if vals.size else 0.0
    return 0.35 / m if m > 0 else 1.0


def _heat(t: np.ndarray) -> np.ndarray:
    """t in [0, 1] -> black, blue, magenta, orange, yellow, white (a perceptually ordered ramp)."""
    stops = np.array([[0, 0, 0], [0.1, 0.1, 0.6], [0.7, 0.1, 0.6], [1.0, 0.5, 0.1], [1.0, 0.95, 0.3],
                      [1.0, 1.0, 1.0]])
    pos = np.clip(t, 0, 1) * (len(stops) - 1)
    i = np.clip(np.floor(pos).astype(int), 0, len(stops) - 2)
    f = (pos - i)[..., None]
    return stops[i] * (1 - f) + stops[i + 1] * f


def error_map(reference: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None,
              decades: float = 5.0) -> np.ndarray:
    """uint8 heat map of |ref - test| (mean over channels) relative to the reference's peak,
    on a log scale: black = 10^-decades of the peak or less, white = the peak."""
    ref = np.nan_to_num(np.asarray(reference, dtype=np.float64))
    err = np.abs(ref - np.nan_to_num(np.asarray(test, dtype=np.float64))).mean(axis=-1)
    peak = float(ref.max()) if ref.size and ref.max() > 0 else 1.0
    t = (np.log10(np.maximum(err / peak, 10.0 ** -decades)) + decades) / decades
    out = _heat(t)
    if mask is not None:
        out[~mask] = 0.0
    return np.round(out * 255).astype(np.uint8)


def side_by_side(*images: np.ndarray, gap: int = 2) -> np.ndarray:
    """Concatenate uint8 images horizontally with a dark gap."""
    h = max(im.shape[0] for im in images)
    parts = []
    for k, im in enumerate(images):
        if im.shape[0] < h:
            im = np.concatenate([im, np.zeros((h - im.shape[0],) + im.shape[1:], np.uint8)], axis=0)
        if k:
            parts.append(np.full((h, gap, 3), 40, np.uint8))
        parts.append(im)
    return np.concatenate(parts, axis=1)
