"""The MERL bin centres above the horizon, as the networks see them: brdfz's own (mainNet)
features, a model's features under its conventions, and the mean cosine, each computed once per
process (read-only arrays in the table's C order)."""

from __future__ import annotations

import numpy as np

from ..brdf import merl_geometric_mask, merl_grid_angles
from ..conventions import Conventions
from ..geometry import mean_cos
from ..mainnet import mainnet_features

_GRID_FEATURES: np.ndarray | None = None
_GRID_BY_CONVENTION: dict = {}
_MEAN_COS: np.ndarray | None = None


def _valid_angles():
    mask = merl_geometric_mask()
    return tuple(g[mask] for g in merl_grid_angles())


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def merl_grid_features() -> np.ndarray:
    """brdfz's own features (mainNets, spec §10) of the MERL bin centres above the horizon."""
    global _GRID_FEATURES
    if _GRID_FEATURES is None:
        _GRID_FEATURES = _frozen(mainnet_features(*_valid_angles()))
    return _GRID_FEATURES


def grid_features(conv: Conventions) -> np.ndarray:
    """A model's features of the MERL bin centres above the horizon."""
    key = conv.features
    if key not in _GRID_BY_CONVENTION:
        _GRID_BY_CONVENTION[key] = _frozen(conv.angle_features(*_valid_angles()))
    return _GRID_BY_CONVENTION[key]


def grid_mean_cos() -> np.ndarray:
    """The mean cosine (``brdfz.geometry.mean_cos``) at the MERL bin centres above the horizon."""
    global _MEAN_COS
    if _MEAN_COS is None:
        _MEAN_COS = _frozen(mean_cos(*_valid_angles()))
    return _MEAN_COS
