"""The weighted blend of latent entries of one model: the latent, the decoder corrections and the
mean-cosine form, as the line, the geodesic and the appearance paths all blend them."""

from __future__ import annotations

import numpy as np

from ..archive.correction import entry_decoding


def mix_latents(latents, weights) -> np.ndarray:
    Z = np.stack([np.asarray(z, np.float64) for z in latents])
    return (np.asarray(weights, np.float64)[:, None] * Z).sum(axis=0).astype(np.float32)


def blend(entries, weights):
    """(z, correction, mean_cos) of the weighted blend of latent entries (one model).

    Per-entry decoder corrections (log-gain and mapped offset) blend with the same weights, an
    entry without one counting as zeros; the mean-cosine form is kept only if every input has it.
    """
    w = np.asarray(weights, np.float64)
    z = mix_latents([e.z for e in entries], w)
    decs = [entry_decoding(e) for e in entries]
    corr = None
    if any(c is not None for c, _ in decs):
        size = next(np.size(c) for c, _ in decs if c is not None)
        corr = sum(x * (np.zeros(size) if c is None else np.asarray(c, np.float64)) for x, (c, _) in zip(w, decs))
    return z, corr, all(m for _, m in decs)
