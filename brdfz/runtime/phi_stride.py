"""Decoding a table at every k-th phi_d bin and interpolating between them.

The NP decoders are smooth along phi_d (their features are cos 2 phi_d and sin 2 phi_d), so
evaluating 1 bin in 4 and interpolating (periodically: phi_d and phi_d + pi are one direction pair)
renders like the full evaluation, at a quarter of the work; measured in
``benchmarks/latent_decode.py``. Only the samples some valid bin interpolates from are evaluated.
"""

from __future__ import annotations

import numpy as np

from ..brdf import merl_bin_centres, merl_geometric_mask
from ..errors import ModelError


class PhiStridePlan:
    """Evaluate a table at every ``stride``-th phi_d bin, then interpolate linearly between them."""

    def __init__(self, stride: int):
        if 180 % stride:
            raise ModelError(f"phi_d stride {stride} does not divide the 180 phi_d bins")
        mask = merl_geometric_mask()
        n = 180 // stride
        i, j, k = np.nonzero(mask)
        pos = k / stride
        m0 = np.floor(pos).astype(np.int64)
        self.t = (pos - m0)[:, None]
        m1 = (m0 + 1) % n
        needed = np.zeros((90, 90, n), bool)
        needed[i, j, m0] = True
        needed[i, j, m1] = True
        slot = np.full((90, 90, n), -1, np.int64)
        si, sj, sm = np.nonzero(needed)
        slot[si, sj, sm] = np.arange(si.size)
        self.i0, self.i1 = slot[i, j, m0], slot[i, j, m1]
        th, td, pd = merl_bin_centres()
        self.angles = (th[si], td[sj], pd[sm * stride])
        self.n_samples = int(si.size)
        self.n_valid = int(i.size)

    def interpolate(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, np.float32)
        return ((1 - self.t) * y[self.i0] + self.t * y[self.i1]).astype(np.float32)


_PLANS: dict = {}


def phi_stride_plan(stride: int) -> PhiStridePlan:
    """The plan of ``stride``, made once per process."""
    if stride not in _PLANS:
        _PLANS[stride] = PhiStridePlan(stride)
    return _PLANS[stride]
