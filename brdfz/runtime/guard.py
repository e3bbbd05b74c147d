"""Renders under generic environments: what a latent refinement fits, and what decides if it is kept.

A better fit in table space is not a better rendering (a least-squares refinement can halve a
table's log-RMSE and render far worse: docs/research.md, "Fitting code: the measurements behind it"). So brdfz fits refinements to *images*: small spheres under environments that brdfz generates
itself (never the environments a bench reports on), rendered with the bench's renderer (MERL
floor lookup at bin centres, median-cut lights), compared by PSNR with peak = the reference's
maximum. Two sets of environments keep the choice honest:
  - FIT (overcast sky, low sun): the image error that the latent and a latent+ correction minimize;
  - CHECK (two-light studio, high sun in a blue sky): a candidate is kept only if its mean PSNR
    there beats the encoder's own output.
Only the few thousand bins those spheres read are decoded.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..brdf import merl_bin_centres, merl_index

SIZE = (64, 128)


def _directions():
    h, w = SIZE
    theta = (np.arange(h) + 0.5) * np.pi / h
    phi = (np.arange(w) + 0.5) * 2 * np.pi / w
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.cos(phi)[None, :], st * np.sin(phi)[None, :], ct), axis=-1)


def _sky(d, zenith, horizon, ground):
    z = d[..., 2]
    up = np.clip(z, 0, 1)[..., None]
    sky = np.asarray(horizon) + (np.asarray(zenith) - np.asarray(horizon)) * np.sqrt(up)
    t = np.clip(0.5 + z / 0.1, 0, 1)[..., None]
    return np.asarray(ground) * (1 - t) + sky * t


def _disc(d, az_deg, el_deg, radius_deg, radiance):
    az, el = np.radians(az_deg), np.radians(el_deg)
    c = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    ang = np.degrees(np.arccos(np.clip(d @ c, -1, 1)))
    return np.clip((radius_deg - ang) / max(radius_deg * 0.2, 0.25) + 0.5, 0, 1)[..., None] * np.asarray(radiance)


def _environment(name: str) -> np.ndarray:
    d = _directions()
    if name == "overcast":
        return _sky(d, (0.9, 0.9, 0.95), (0.6, 0.6, 0.6), (0.15, 0.15, 0.15))
    if name == "low-sun":
        return (_sky(d, (0.10, 0.18, 0.45), (0.45, 0.35, 0.30), (0.05, 0.05, 0.05))
                + _disc(d, 200.0, 12.0, 2.0, (900.0, 700.0, 450.0)))
    if name == "studio":
        return 0.03 + _disc(d, 140.0, 40.0, 10.0, (30.0, 30.0, 30.0)) + _disc(d, 250.0, 25.0, 6.0, (15.0, 17.0, 20.0))
    if name == "high-sun":
        return (_sky(d, (0.15, 0.30, 0.80), (0.70, 0.80, 0.95), (0.25, 0.22, 0.18))
                + _disc(d, 150.0, 60.0, 1.0, (4000.0, 3800.0, 3500.0)))
    raise ValueError(name)


@dataclass(frozen=True)
class RenderSet:
    names: tuple
    resolution: int
    lights: int


FIT = RenderSet(("overcast", "low-sun"), 16, 32)
CHECK = RenderSet(("studio", "high-sun"), 24, 32)


@lru_cache(maxsize=8)
def generic_environment(name: str):
    from ..bench.envmap import Envmap

    return Envmap(name, _environment(name).astype(np.float32), source="generated")


def bin_angles(flat: np.ndarray):
    th, td, pd = merl_bin_centres()
    i, rem = np.divmod(flat, 90 * 180)
    j, k = np.divmod(rem, 180)
    return th[i], td[j], pd[k]


def sphere_set(spheres: tuple):
    """(spheres, the bins they read, each sphere's terms as positions into those bins)."""
    bins = np.unique(np.concatenate([s.idx for s in spheres]))
    # Positions into ``bins``: a render is then one gather and a reduceat.
    pos = tuple(np.searchsorted(bins, s.idx) for s in spheres)
    return spheres, bins, pos


@lru_cache(maxsize=4)
def _spheres(rs: RenderSet):
    from ..bench.render import LitSphere

    return sphere_set(tuple(LitSphere(generic_environment(n), rs.resolution, rs.lights) for n in rs.names))


def reference_at_bins(obs, flat: np.ndarray):
    """(f_r (B, 3), known (B,)) of the input at those bins: its interpolation, or its own samples."""
    if obs.interpolant is not None:
        f = np.asarray(obs.interpolant(*bin_angles(flat)), np.float64)
        ok = np.all(np.isfinite(f), axis=1)
        return np.where(ok[:, None], np.clip(f, 0, None), 0.0), ok
    known = np.zeros(flat.size, bool)
    f = np.zeros((flat.size, 3))
    if len(obs):
        i, j, k = merl_index(obs.theta_h, obs.theta_d, obs.phi_d)
        obs_flat = (i * 90 + j) * 180 + k
        order = np.argsort(obs_flat, kind="stable")
        sorted_flat = obs_flat[order]
        pos = np.clip(np.searchsorted(sorted_flat, flat), 0, sorted_flat.size - 1)
        known = sorted_flat[pos] == flat
        f[known] = obs.rgb[order[pos[known]]]
    known &= np.all(np.isfinite(f), axis=1)
    f[~known] = 0.0
    return np.clip(f, 0, None), known


class GenericRenders:
    """Sphere renders of one input and of candidates under one RenderSet."""

    def __init__(self, obs, rs: RenderSet, spheres=None):
        """``spheres`` (a ``sphere_set``) instead of ``rs``'s: benchmarks only (e.g. an upper bound
        fitted to the bench's own environments, which no shipped path may see)."""
        self.spheres, self.bins, self.pos = spheres if spheres is not None else _spheres(rs)
        self.angles = bin_angles(self.bins)
        self.ref, self.known = reference_at_bins(obs, self.bins)
        self.ref_images = self.images(self.ref)
        self.peaks = [max(float(im.max()), 1e-12) for im in self.ref_images]

    def images(self, f_at_bins: np.ndarray) -> list:
        """Pixel radiance (P, 3) per environment; bins the input lacks count as 0 on both sides."""
        f = np.where(self.known[:, None] & np.isfinite(f_at_bins), np.clip(f_at_bins, 0, None), 0.0)
        out = []
        for s, pos in zip(self.spheres, self.pos):
            vals = f[pos] * s.coef
            img = np.zeros((s.n_pixels, 3))
            if s._starts.size:
                img[s._lit_pixels] = np.add.reduceat(vals, s._starts, axis=0)
            out.append(img)
        return out

    def residual(self, f_at_bins: np.ndarray) -> np.ndarray:
        """Image errors relative to each reference's peak, scaled so that sum(r^2) = mean MSE / peak^2."""
        parts = [(im - ref).ravel() / (peak * np.sqrt(ref.size * len(self.spheres)))
                 for im, ref, peak in zip(self.images(f_at_bins), self.ref_images, self.peaks)]
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e3)

    def score(self, f_at_bins: np.ndarray) -> float:
        """Mean PSNR (dB) over the environments."""
        ps = []
        for im, ref, peak in zip(self.images(f_at_bins), self.ref_images, self.peaks):
            mse = float(np.mean((im - ref) ** 2))
            ps.append(10 * np.log10(peak * peak / mse) if mse > 0 else 200.0)
        return float(np.mean(ps))
