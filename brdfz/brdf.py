"""The in-memory model of an isotropic measured BRDF.

``Observations``: any set of (theta_h, theta_d, phi_d) with linear RGB f_r (1/sr), whatever the
sampling pattern (an RGL file's own adaptive pattern, a sparse subset of a MERL table...).

``MerlTable``: the dense MERL grid, 90 theta_h x 90 theta_d x 180 phi_d, as a special case.

Grid convention (also in spec/FORMAT.md): bin (i, j, k) stands for the bin *centre*
    theta_h = ((i + 0.5) / 90)^2 * pi/2     (MERL's square-root index, dense near the highlight)
    theta_d = (j + 0.5) / 90 * pi/2
    phi_d   = (k + 0.5) / 180 * pi
Renderers look MERL tables up with floor(), so a bin's value stands for the whole bin and its
centre is the least-biased point to sample it at. Entries whose centre lies below the horizon
(cos theta_i <= 0 or cos theta_o <= 0) are "missing" (written negative, as MERL does).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import FormatError
from .geometry import cos_terms

N_TH, N_TD, N_PD = 90, 90, 180
MERL_SHAPE = (N_TH, N_TD, N_PD)
MERL_SIZE = N_TH * N_TD * N_PD  # 1,458,000


def merl_bin_centres():
    """1-D sample positions (radians) of the three MERL axes under the bin-centre convention."""
    th = ((np.arange(N_TH) + 0.5) / N_TH) ** 2 * (np.pi / 2)
    td = (np.arange(N_TD) + 0.5) / N_TD * (np.pi / 2)
    pd = (np.arange(N_PD) + 0.5) / N_PD * np.pi
    return th, td, pd


def merl_grid_angles():
    """(theta_h, theta_d, phi_d) arrays of shape (90, 90, 180) at the bin centres."""
    th, td, pd = merl_bin_centres()
    return np.meshgrid(th, td, pd, indexing="ij")


_GEOMETRIC_VALID: np.ndarray | None = None


def merl_geometric_mask() -> np.ndarray:
    """Boolean (90, 90, 180): bins whose centre has both directions above the horizon."""
    global _GEOMETRIC_VALID
    if _GEOMETRIC_VALID is None:
        ci, co = cos_terms(*merl_grid_angles())
        _GEOMETRIC_VALID = (ci > 0) & (co > 0)
        _GEOMETRIC_VALID.setflags(write=False)
    return _GEOMETRIC_VALID


def merl_index(theta_h, theta_d, phi_d):
    """MERL's own lookup: angles -> (i, j, k) bins (floor, clamped; phi_d folded into [0, pi))."""
    theta_h = np.asarray(theta_h, dtype=np.float64)
    theta_d = np.asarray(theta_d, dtype=np.float64)
    phi_d = np.mod(np.asarray(phi_d, dtype=np.float64), np.pi)
    i = np.floor(np.sqrt(np.clip(theta_h, 0, None) / (np.pi / 2)) * N_TH)
    j = np.floor(theta_d / (np.pi / 2) * N_TD)
    k = np.floor(phi_d / np.pi * N_PD)
    return (
        np.clip(i, 0, N_TH - 1).astype(np.int64),
        np.clip(j, 0, N_TD - 1).astype(np.int64),
        np.clip(k, 0, N_PD - 1).astype(np.int64),
    )


@dataclass
class Observations:
    """Scattered BRDF samples: angles (N,) each, rgb (N, 3) f_r in 1/sr, all finite and >= 0."""

    theta_h: np.ndarray
    theta_d: np.ndarray
    phi_d: np.ndarray
    rgb: np.ndarray
    name: str = ""
    source_format: str = ""
    # The continuous BRDF the samples come from, when the format defines one (an RGL file's own
    # interpolation): (theta_h, theta_d, phi_d) -> f_r (N, 3). Subsets drop it: a subset stands for
    # sparser data, which the full file's function would not be.
    interpolant: object = field(default=None, repr=False, compare=False)
    # How renderers evaluate the source, when that is not the reciprocal interpolation: (wi, wo)
    # unit vectors -> f_r cos theta_o (N, 3), wi the direction a path tracer's camera ray comes
    # from (an RGL file in Mitsuba's ``measured``). Subsets drop it, as the interpolant.
    eval_cos: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.theta_h = np.asarray(self.theta_h, dtype=np.float64).ravel()
        self.theta_d = np.asarray(self.theta_d, dtype=np.float64).ravel()
        self.phi_d = np.asarray(self.phi_d, dtype=np.float64).ravel()
        self.rgb = np.asarray(self.rgb, dtype=np.float64).reshape(-1, 3)
        n = self.rgb.shape[0]
        if not (self.theta_h.size == self.theta_d.size == self.phi_d.size == n):
            raise ValueError("angle arrays and rgb must have the same length")

    def __len__(self) -> int:
        return self.rgb.shape[0]

    def subset(self, index) -> "Observations":
        return Observations(
            self.theta_h[index], self.theta_d[index], self.phi_d[index], self.rgb[index],
            name=self.name, source_format=self.source_format,
        )

    def random_fraction(self, fraction: float, seed: int = 0) -> "Observations":
        """Keep a random ``fraction`` of the observations (sparse-input experiments)."""
        rng = np.random.default_rng(seed)
        n = max(1, int(round(len(self) * fraction)))
        return self.subset(np.sort(rng.choice(len(self), size=n, replace=False)))


MERL_SCALE = np.array([1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0])
MISSING_STORED = -1.0  # what we write for entries without a measurement (any negative means missing)


class MerlTable:
    """Dense MERL table.

    ``stored`` (90, 90, 180, 3) float64 holds values in MERL's file units (f_r / channel scale),
    negative where there is no measurement; keeping them as read is what makes read -> write
    byte-exact. ``rgb`` is the f_r view (1/sr) with NaN at missing entries.
    """

    def __init__(self, stored: np.ndarray, name: str = "", meta: dict | None = None):
        stored = np.asarray(stored, dtype=np.float64)
        if stored.shape != MERL_SHAPE + (3,):
            raise FormatError(f"MERL table must have shape {MERL_SHAPE + (3,)}, got {stored.shape}")
        self.stored = stored
        self.name = name
        self.meta = dict(meta or {})

    @classmethod
    def from_rgb(cls, rgb: np.ndarray, name: str = "", meta: dict | None = None) -> "MerlTable":
        """Build from f_r values (1/sr); NaN (or negative) entries become missing."""
        rgb = np.asarray(rgb, dtype=np.float64)
        if rgb.shape != MERL_SHAPE + (3,):
            raise FormatError(f"MERL table must have shape {MERL_SHAPE + (3,)}, got {rgb.shape}")
        missing = ~np.all(np.isfinite(rgb) & (rgb >= 0), axis=-1)
        stored = rgb / MERL_SCALE
        stored[missing] = MISSING_STORED
        return cls(stored, name=name, meta=meta)

    @property
    def valid(self) -> np.ndarray:
        """Entries measured in all three channels (a negative in any channel means missing)."""
        return np.all(self.stored >= 0, axis=-1)

    @property
    def rgb(self) -> np.ndarray:
        out = self.stored * MERL_SCALE
        out[~self.valid] = np.nan
        return out

    def to_observations(self) -> Observations:
        v = self.valid
        th, td, pd = merl_grid_angles()
        return Observations(th[v], td[v], pd[v], self.stored[v] * MERL_SCALE,
                            name=self.name, source_format="merl")

    @classmethod
    def from_function(cls, fn, name: str = "", chunk: int = 1 << 18, progress=None,
                      fraction: float = 1.0, seed: int = 0) -> "MerlTable":
        """Tabulate ``fn(theta_h, theta_d, phi_d) -> (N, 3) f_r`` at the bin centres above the horizon.

        ``fraction < 1`` measures only a random subset of those bins (the others are missing, as
        unmeasured MERL entries are): a cheaper table with the same sampling distribution.
        """
        th, td, pd = merl_grid_angles()
        mask = merl_geometric_mask()
        if fraction < 1:
            keep = np.flatnonzero(mask)
            rng = np.random.default_rng(seed)
            keep = np.sort(rng.choice(keep, size=max(1, int(round(keep.size * fraction))), replace=False))
            mask = np.zeros(mask.shape, bool)
            mask.flat[keep] = True
        out = np.full(MERL_SHAPE + (3,), np.nan)
        a, b, c = th[mask], td[mask], pd[mask]
        vals = np.empty((a.size, 3))
        for s in range(0, a.size, chunk):
            vals[s:s + chunk] = fn(a[s:s + chunk], b[s:s + chunk], c[s:s + chunk])
            if progress is not None:
                progress(min(chunk, a.size - s))
        out[mask] = vals
        return cls.from_rgb(out, name=name)
