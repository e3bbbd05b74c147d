"""Mapped values at the MERL bin centres -> a MERL table, with a latent entry's decoding options
(spec section 7.1: residual network, gain and offset, mean-cosine input)."""

from __future__ import annotations

import numpy as np

from ..brdf import MerlTable, merl_geometric_mask
from ..conventions import Conventions
from ..mainnet import residual_eval, unmap_values
from .grid import grid_mean_cos, merl_grid_features


def grid_residual(layers) -> np.ndarray:
    """A residual network's output at the valid bin centres (float64, in the table's C order)."""
    return residual_eval(layers, merl_grid_features()).astype(np.float64)


def table_from_mapped(y: np.ndarray, name: str = "", conventions: Conventions | None = None,
                      mean_cos_input: bool = False, correction=None) -> MerlTable:
    """Mapped values at the valid bin centres -> MerlTable (below-horizon entries missing).

    ``correction``: a latent+ correction (6 values: per-channel f_r log-gain, then mapped offset).
    """
    rgb = np.full((90, 90, 180, 3), np.nan)
    if correction is not None:
        y = np.asarray(y, np.float64) + np.asarray(correction, np.float64)[3:]
    with np.errstate(over="ignore"):
        f = conventions.unmap_values(y) if conventions is not None else unmap_values(y)
    if mean_cos_input:
        f /= grid_mean_cos()[:, None]
    if correction is not None:
        f *= np.exp(np.asarray(correction, np.float64)[:3])
    rgb[merl_geometric_mask()] = f
    return MerlTable.from_rgb(rgb, name=name)
