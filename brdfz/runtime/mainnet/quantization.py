"""Storage rounding of mainNet weights, exact (as the archive stores them) and fast (inside
quantization-aware fine-tuning steps, numpy and torch).

Storage dtypes (spec/FORMAT.md, "mainnet entries"):

- ``float32``, ``float16``: every tensor as such;
- ``int8``: every tensor (weights and biases) as int8 with one float32 scale per tensor;
- ``mixed`` (format 2.0): the first and the last layer float16; the weight matrices between them
  int8 with one float16 scale per output channel (column), all biases float16 (payload sizes:
  spec section 18). int8 hurts most in the last layer, which sets the output, and in the first,
  on the angle features, while a per-column scale makes the middle matrices nearly free
  (docs/research.md, "Fitting code: the measurements behind it").

Quantization-aware training (``finetune.finetune_layers(qat_dtype=...)``) rounds the weights with
:func:`qat_round` in the forward pass and passes the gradient straight through to the float32
weights; the scale follows the weights (max |w| / 127 per tensor, or per column for mixed), as the archive
writer's canonical scale does to float32 rounding.
"""

from __future__ import annotations

import numpy as np

from ...archive.storage import MAINNET_DTYPES
from ...archive.weights import (
    F16, I8_COLUMNS, INT8_FLUSH, MIXED_DTYPES, decode_weights, encode_weights, mixed_tensor_kinds,
)
from ...errors import BrdfzError
from ...mainnet import widths_of

QUANTIZED_DTYPES = ("int8", "mixed", "mixed8")  # fitted by a quantization-aware continuation


def check_dtype(dtype: str) -> None:
    """A BrdfzError unless ``dtype`` is a mainNet storage dtype."""
    if dtype not in MAINNET_DTYPES:
        raise BrdfzError(f"unknown mainnet dtype {dtype!r} (one of {', '.join(MAINNET_DTYPES)})")


def quantize_layers(layers, dtype: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The float32 values the archive stores for ``layers`` in ``dtype`` (through the archive's own
    encoder and decoder, so exactly what a reader gets back)."""
    check_dtype(dtype)
    layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in layers]
    if dtype == "float32":
        return [(W.copy(), b.copy()) for W, b in layers]
    try:
        return decode_weights(encode_weights(layers, dtype), widths_of(layers), dtype)
    except ValueError as e:
        raise BrdfzError(f"cannot store the mainNet as {dtype}: {e}") from None


def _tensor_kind(dtype: str, is_weight: bool, layer: int, n_layers: int) -> str:
    """float32 | float16 | int8 (per tensor, float32 scale) | I8_COLUMNS | I8_TENSOR (float16 scales)."""
    if dtype in MIXED_DTYPES:
        return mixed_tensor_kinds(dtype, layer, n_layers)[0 if is_weight else 1]
    return dtype


def _round_int8(t: np.ndarray, per_column: bool, float16_scale: bool) -> np.ndarray:
    """int8 rounding with the scale max |t| / 127 per tensor or per column (axis 0), the scale a
    float32 or rounded up to float16 as the mixed dtypes store it."""
    axis = 0 if per_column else None
    m = np.max(np.abs(t), axis=axis, keepdims=True) if t.size else np.zeros((1,) * t.ndim, t.dtype)
    ok = m >= INT8_FLUSH
    s = np.where(ok, m / np.float32(127), np.float32(1)).astype(np.float32)
    if float16_scale:
        with np.errstate(over="ignore"):
            h = s.astype(np.float16)
        up = h.astype(np.float32) * np.float32(127) < m
        h[up] = np.nextafter(h[up], np.float16(np.inf))
        down = np.nextafter(h, np.float16(0))
        h = np.where(down.astype(np.float32) * np.float32(127) >= m, down, h)
        s = h.astype(np.float32)
    return np.where(ok, np.clip(np.rint(t / s), -127, 127) * s, 0).astype(np.float32)


def qat_round(t: np.ndarray, dtype: str, is_weight: bool, layer: int = 0, n_layers: int = 1) -> np.ndarray:
    """Fast storage rounding of one tensor (numpy) of layer ``layer`` (0-based) of ``n_layers``,
    used inside quantization-aware steps."""
    kind = _tensor_kind(dtype, is_weight, layer, n_layers)
    if kind == "float32":
        return t
    if kind in ("float16", F16):
        with np.errstate(over="ignore"):
            return np.clip(t, -65504, 65504).astype(np.float16).astype(np.float32)
    return _round_int8(t, kind == I8_COLUMNS, kind != "int8")


def qat_round_torch(t, dtype: str, is_weight: bool, layer: int = 0, n_layers: int = 1):
    """:func:`qat_round` in torch (no gradient through it: the caller applies the straight-through
    estimator ``t + (qat_round_torch(t) - t).detach()``)."""
    import torch

    kind = _tensor_kind(dtype, is_weight, layer, n_layers)
    if kind == "float32":
        return t
    if kind in ("float16", F16):
        return t.clamp(-65504, 65504).half().float()
    m = t.detach().abs()
    m = m.amax(dim=0, keepdim=True) if kind == I8_COLUMNS else m.max()
    ok = m >= INT8_FLUSH
    s = torch.where(ok, m / 127.0, torch.ones_like(m))
    if kind != "int8":  # the float16 scale the archive stores (smallest with s * 127 >= m)
        h = s.half()
        h = torch.where(h.float() * 127.0 < m, torch.nextafter(h, torch.full_like(h, float("inf"))), h)
        down = torch.nextafter(h, torch.zeros_like(h))
        s = torch.where(down.float() * 127.0 >= m, down, h).float()
        s = torch.where(ok, s, torch.ones_like(s))
    q = torch.clamp(torch.round(t / s), -127, 127) * s
    return torch.where(ok, q, torch.zeros_like(q))
