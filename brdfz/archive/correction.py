"""A latent entry's correction block (spec section 7.1) as the encoder and the decoders use it:
per-channel gain and offset values and/or the mean-cosine form, to and from (kind, values)."""

from __future__ import annotations

import numpy as np

from ..errors import BrdfzError
from .entries import CORRECTION_GAIN_OFFSET, CORRECTION_MEAN_COS, CORRECTION_SIZES


def correction_block(correction, mean_cos_input: bool):
    """The entry's correction block (kind, values) for a latent+ correction and/or the mean-cos form."""
    kind = (CORRECTION_GAIN_OFFSET if correction is not None else 0) | (CORRECTION_MEAN_COS if mean_cos_input else 0)
    if not kind:
        return None
    return kind, (np.asarray(correction, np.float32) if correction is not None else np.zeros(0, np.float32))


def entry_decoding(entry) -> tuple:
    """(gain/offset values or None, mean_cos_input) of a latent entry's correction block."""
    corr = getattr(entry, "correction", None)
    if corr is None:
        return None, False
    kind, values = corr
    if kind not in CORRECTION_SIZES:
        raise BrdfzError(f"entry {entry.name!r}: unknown correction kind {kind}")
    return (np.asarray(values, np.float32) if kind & CORRECTION_GAIN_OFFSET else None), bool(kind & CORRECTION_MEAN_COS)
