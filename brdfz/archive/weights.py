"""The weight encodings of a mainNet payload (spec/FORMAT.md section 7.2): float32, float16, int8
(one float32 scale per tensor) and the mixed dtypes (int8 matrices with a float16 scale per column),
with the canonical scales and rounding of section 14 that make write -> read -> write byte-identical.
The network these weights define is :mod:`brdfz.mainnet`.
"""

from __future__ import annotations

import numpy as np

from ..mainnet import param_count
from . import layout as L

INT8_FLUSH = 2.0 ** -100  # int8 tensors with max |t| below this are stored as zeros (scale 0)


# --- int8: value = scale * q, q in [-127, 127], one float32 scale per tensor ---------------------

_F127 = np.float32(127)


def int8_scale(t: np.ndarray) -> np.float32:
    """Canonical per-tensor scale: the smallest float32 s with float32(s * 127) >= max |t|.

    With this choice quantizing the dequantized values gives back the same (scale, q): write ->
    read -> write is byte-identical. Tensors with max |t| < 2**-100 get scale 0 (all zeros).
    """
    t = np.asarray(t, dtype=np.float32)
    m = np.float32(np.max(np.abs(t))) if t.size else np.float32(0)
    if not m >= INT8_FLUSH:
        return np.float32(0)
    s = np.float32(np.float64(m) / 127.0)
    up, down = np.float32(np.inf), np.float32(0)
    while np.float32(s * _F127) < m:
        s = np.nextafter(s, up)
    while True:
        p = np.nextafter(s, down)
        if np.float32(p * _F127) >= m:
            s = p
        else:
            return np.float32(s)


def quantize_int8(t: np.ndarray) -> tuple[np.float32, np.ndarray]:
    """float32 tensor -> (scale, q int8) with q = round-half-even(t / scale) computed in float64."""
    t = np.asarray(t, dtype=np.float32)
    s = int8_scale(t)
    if s == 0:
        return s, np.zeros(t.shape, dtype=np.int8)
    q = np.clip(np.rint(t.astype(np.float64) / np.float64(s)), -127, 127).astype(np.int8)
    return s, q


def dequantize_int8(scale, q: np.ndarray) -> np.ndarray:
    """value = scale * q, one float32 multiplication (round to nearest)."""
    return (np.float32(scale) * np.asarray(q).astype(np.float32)).astype(np.float32)


def encode_weights(layers, dtype: str) -> bytes:
    """The uncompressed mainNet payload of spec section "mainnet entries" for float32 ``layers``.

    float32/float16: every tensor in the order W1, b1, W2, b2, ... (row-major, little-endian).
    int8: the 2L float32 scales (W1, b1, W2, b2, ...) first, then the int8 tensors in that order.
    Raises ValueError for values float16 cannot hold.
    """
    tensors = [t for W, b in layers for t in (np.asarray(W, np.float32), np.asarray(b, np.float32))]
    if dtype == "float32":
        return b"".join(np.ascontiguousarray(t, dtype="<f4").tobytes() for t in tensors)
    if dtype == "float16":
        return _float16_bytes(tensors)
    if dtype == "int8":
        pairs = [quantize_int8(t) for t in tensors]
        scales = np.array([s for s, _ in pairs], dtype="<f4").tobytes()
        return scales + b"".join(np.ascontiguousarray(q, dtype=np.int8).tobytes() for _, q in pairs)
    if dtype in MIXED_DTYPES:
        out, n = [], len(tensors) // 2
        for i, pair in enumerate(zip(tensors[0::2], tensors[1::2])):
            for t, kind in zip(pair, mixed_tensor_kinds(dtype, i, n)):
                out.append(_mixed_tensor_bytes(t, kind))
        return b"".join(out)
    raise ValueError(f"unknown mainnet dtype {dtype!r}")


def _float16_bytes(tensors) -> bytes:
    with np.errstate(over="ignore"):
        half = [np.ascontiguousarray(t, dtype="<f2") for t in tensors]
    if not all(np.all(np.isfinite(h)) for h in half):
        raise ValueError("a weight is outside the float16 range (|w| > 65504)")
    return b"".join(h.tobytes() for h in half)


# --- mixed: int8 weight matrices with one float16 scale per output channel (column) ---

_F16_MAX_SCALE = np.float16(65504)


def int8_column_scale(a: float) -> np.float16:
    """Canonical float16 scale of a column with max |w| = ``a`` (float32): the smallest float16 s
    with float32(float32(s) * 127) >= a; 0 when a < 2**-100. ValueError if no float16 is enough."""
    a = np.float32(a)
    if not a >= INT8_FLUSH:
        return np.float16(0)
    if np.float32(np.float32(_F16_MAX_SCALE) * _F127) < a:
        raise ValueError("a weight is outside the int8c range (|w| > 65504 * 127)")
    with np.errstate(over="ignore", under="ignore"):
        s = np.float16(np.float64(a) / 127.0)
    if not np.isfinite(s):
        s = _F16_MAX_SCALE
    up, down = np.float16(np.inf), np.float16(0)
    while np.float32(np.float32(s) * _F127) < a:
        s = np.nextafter(s, up)
    while s > 0:
        p = np.nextafter(s, down)
        if np.float32(np.float32(p) * _F127) >= a:
            s = p
        else:
            break
    return np.float16(s)


def quantize_int8_columns(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float32 matrix (in, out) -> (float16 scales (out,), q int8 (in, out)), q = round-half-even(w / s)
    in float64, clamped to [-127, 127]; a column with scale 0 is all zeros."""
    W = np.asarray(W, dtype=np.float32)
    amax = np.max(np.abs(W), axis=0) if W.shape[0] else np.zeros(W.shape[1], np.float32)
    scales = np.array([int8_column_scale(a) for a in amax], dtype=np.float16)
    s64 = scales.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(s64 > 0, np.rint(W.astype(np.float64) / np.where(s64 > 0, s64, 1.0)), 0.0)
    return scales, np.clip(q, -127, 127).astype(np.int8)


# --- the mixed dtypes: each tensor float16 or int8 (a float16 scale per column or per tensor) ---

F16, I8_COLUMNS, I8_TENSOR = "float16", "int8 per column", "int8 per tensor"
MIXED_DTYPES = ("mixed", "mixed8")


def mixed_tensor_kinds(dtype: str, i: int, n_layers: int) -> tuple[str, str]:
    """How layer ``i`` (0-based) of ``n_layers`` stores (W, b) in a mixed dtype (spec 7.2).

    mixed (Dtype 4): the first and the last layer float16, the matrices between them int8 per
    column, every bias float16. mixed8 (Dtype 5): the first layer float16 (the angle features' layer,
    where int8 hurts most), every other matrix int8 per column, the hidden biases int8 per tensor,
    the output bias float16.
    """
    if dtype == "mixed":
        return (F16, F16) if i == 0 or i == n_layers - 1 else (I8_COLUMNS, F16)
    if dtype == "mixed8":
        if i == 0:
            return F16, F16
        return (I8_COLUMNS, F16) if i == n_layers - 1 else (I8_COLUMNS, I8_TENSOR)
    raise ValueError(f"{dtype!r} is not a mixed mainnet dtype")


def mixed_float16_layer(i: int, n_layers: int) -> bool:
    """Dtype "mixed": layer ``i`` (0-based) of ``n_layers`` is float16 (the first and the last)."""
    return mixed_tensor_kinds("mixed", i, n_layers)[0] == F16


def _mixed_tensor_bytes(t: np.ndarray, kind: str) -> bytes:
    if kind == F16:
        return _float16_bytes([t])
    scales, q = quantize_int8_columns(t if kind == I8_COLUMNS else t.reshape(-1, 1))
    return scales.astype("<f2").tobytes() + np.ascontiguousarray(q, np.int8).tobytes()


def _mixed_tensor_size(shape, kind: str) -> int:
    n = int(np.prod(shape))
    if kind == F16:
        return 2 * n
    return n + (2 * int(shape[1]) if kind == I8_COLUMNS else 2)


def payload_size(widths, dtype: str) -> int:
    """S of spec section 7.2: the uncompressed payload's bytes for ``widths`` stored as ``dtype``."""
    n_layers = len(widths) - 1
    if dtype in MIXED_DTYPES:
        return sum(_mixed_tensor_size(shape, kind)
                   for i, (a, b) in enumerate(zip(widths[:-1], widths[1:]))
                   for shape, kind in zip(((int(a), int(b)), (int(b),)), mixed_tensor_kinds(dtype, i, n_layers)))
    return param_count(widths) * L.DTYPE_SIZES[dtype] + (8 * n_layers if dtype == "int8" else 0)


def decode_weights(payload: bytes, widths, dtype: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Inverse of :func:`encode_weights` -> float32 layers. Raises ValueError on forbidden values
    (NaN/inf weights or scales, negative scales, int8 -128). ``len(payload)`` must be exact."""
    if len(payload) != payload_size(widths, dtype):
        raise ValueError(f"payload is {len(payload)} bytes, widths need {payload_size(widths, dtype)}")
    shapes = [s for a, b in zip(widths[:-1], widths[1:]) for s in ((a, b), (b,))]
    out: list[np.ndarray] = []
    pos = 0
    if dtype == "int8":
        scales = np.frombuffer(payload, dtype="<f4", count=len(shapes)).astype(np.float32)
        if not np.all(np.isfinite(scales)):
            raise ValueError("an int8 scale is NaN or infinite")
        if np.any(scales < 0) or np.any(np.signbit(scales)):
            raise ValueError("an int8 scale is negative")
        pos = 4 * len(shapes)
        for s, shape in zip(scales, shapes):
            n = int(np.prod(shape))
            q = np.frombuffer(payload, dtype=np.int8, count=n, offset=pos)
            if np.any(q == -128):
                raise ValueError("int8 value -128 is reserved")
            out.append(dequantize_int8(s, q).reshape(shape))
            pos += n
    elif dtype in MIXED_DTYPES:
        n_layers = len(widths) - 1
        for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
            for shape, kind in zip(((a, b), (b,)), mixed_tensor_kinds(dtype, i, n_layers)):
                t, pos = _read_mixed_tensor(payload, pos, shape, kind)
                out.append(t)
    else:
        code = "<f4" if dtype == "float32" else "<f2"
        size = 4 if dtype == "float32" else 2
        for shape in shapes:
            n = int(np.prod(shape))
            t = np.frombuffer(payload, dtype=code, count=n, offset=pos).astype(np.float32)
            if not np.all(np.isfinite(t)):
                raise ValueError(f"a {dtype} weight is NaN or infinite")
            out.append(t.reshape(shape))
            pos += n * size
    return [(out[2 * i], out[2 * i + 1]) for i in range(len(out) // 2)]


def _read_mixed_tensor(payload: bytes, pos: int, shape, kind: str) -> tuple[np.ndarray, int]:
    n = int(np.prod(shape))
    label = "weight" if len(shape) == 2 else "bias"
    if kind == F16:
        t = np.frombuffer(payload, dtype="<f2", count=n, offset=pos).astype(np.float32)
        if not np.all(np.isfinite(t)):
            raise ValueError(f"a float16 {label} is NaN or infinite")
        return t.reshape(shape), pos + 2 * n
    cols = int(shape[1]) if kind == I8_COLUMNS else 1
    scales = np.frombuffer(payload, dtype="<f2", count=cols, offset=pos).astype(np.float32)
    pos += 2 * cols
    if not np.all(np.isfinite(scales)):
        raise ValueError("an int8 scale is NaN or infinite")
    if np.any(np.signbit(scales)):
        raise ValueError("an int8 scale is negative")
    q = np.frombuffer(payload, dtype=np.int8, count=n, offset=pos).reshape(-1, cols)
    if np.any(q == -128):
        raise ValueError("int8 value -128 is reserved")
    return (scales[None, :] * q.astype(np.float32)).astype(np.float32).reshape(shape), pos + n
