"""Storage rounding of mainNet weights, exact (as the archive stores them) and fast (inside
quantization-aware fine-tuning steps, numpy and torch).

Storage dtypes (spec/FORMAT.md, "mainnet entries"):

- ``float32``, ``float16``: every tensor as such;
- ``int8``: every tensor (weights and biases) as int8 with one float32 scale per tensor;
- ``mixed`` (format 2.0): the first layer float16; the other layers' weights int8 with one float32
  scale per tensor, all biases float16: 2,438 payload bytes for the default widths (float16:
  4,518; int8: 2,299). The first layer is the one that int8 hurts: on the fp16 entry of
  aluminium (NBRDF MERL), rounding only W1/b1 to per-tensor int8 raised the mapped RMSE from
  0.0224 to 0.0370, rounding any one other layer to at most 0.0247 (``benchmarks/mainnet_quantization.py``
  reports the rendering effect).

Quantization-aware training (``finetune.finetune_layers(qat_dtype=...)``) rounds the weights with
:func:`qat_round` in the forward pass and passes the gradient straight through to the float32
weights; the scale follows the weights (max |w| / 127 per tensor), as the archive
writer's canonical scale does to float32 rounding.
"""

from __future__ import annotations

import numpy as np

from ...errors import BrdfzError
from .network import widths_of

DTYPES = ("float32", "float16", "int8", "mixed")
INT8_FLUSH = 2.0 ** -100


def quantize_layers(layers, dtype: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The float32 values the archive stores for ``layers`` in ``dtype`` (through the archive's own
    encoder and decoder, so exactly what a reader gets back)."""
    if dtype not in DTYPES:
        raise BrdfzError(f"unknown mainnet dtype {dtype!r} (one of {', '.join(DTYPES)})")
    layers = [(np.asarray(W, np.float32), np.asarray(b, np.float32)) for W, b in layers]
    if dtype == "float32":
        return [(W.copy(), b.copy()) for W, b in layers]
    from ...archive.mainnet import decode_weights, encode_weights

    try:
        return decode_weights(encode_weights(layers, dtype), widths_of(layers), dtype)
    except ValueError as e:
        raise BrdfzError(f"cannot store the mainNet as {dtype}: {e}") from None


def _round_int8(t: np.ndarray, axis) -> np.ndarray:
    m = np.max(np.abs(t), axis=axis, keepdims=True) if t.size else np.zeros((1,) * t.ndim, t.dtype)
    ok = m >= INT8_FLUSH
    s = np.where(ok, m / np.float32(127), np.float32(1)).astype(np.float32)
    return np.where(ok, np.clip(np.rint(t / s), -127, 127) * s, 0).astype(np.float32)


def _as_float16(dtype: str, is_weight: bool, layer: int) -> bool:
    return dtype == "float16" or (dtype == "mixed" and (layer == 0 or not is_weight))


def qat_round(t: np.ndarray, dtype: str, is_weight: bool, layer: int = 0) -> np.ndarray:
    """Fast storage rounding of one tensor (numpy) of layer ``layer`` (0-based), used inside
    quantization-aware steps."""
    if dtype == "float32":
        return t
    if _as_float16(dtype, is_weight, layer):
        with np.errstate(over="ignore"):
            return np.clip(t, -65504, 65504).astype(np.float16).astype(np.float32)
    return _round_int8(t, None)


def qat_round_torch(t, dtype: str, is_weight: bool, layer: int = 0):
    """:func:`qat_round` in torch (no gradient through it: the caller applies the straight-through
    estimator ``t + (qat_round_torch(t) - t).detach()``)."""
    import torch

    if dtype == "float32":
        return t
    if _as_float16(dtype, is_weight, layer):
        return t.clamp(-65504, 65504).half().float()
    m = t.detach().abs().max()
    ok = m >= INT8_FLUSH
    s = torch.where(ok, m / 127.0, torch.ones_like(m))
    q = torch.clamp(torch.round(t / s), -127, 127) * s
    return torch.where(ok, q, torch.zeros_like(q))
