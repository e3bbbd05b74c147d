"""Importance sampling that follows the material: a tabulated warp in half-vector space.

For an isotropic BRDF the reflected lobe of every material we store sits around the half vector
h = n (the mirror direction), whatever the incident direction, so a table over h resolves it at
every elevation. For each of ``n_theta_i`` slices of incident elevation (uniform in theta_i) the
sampler tabulates the integrand of the rendering equation, luminance(f_r) cos theta_o, averaged
over ``theta_supersample`` elevations from the slice's lower to its upper edge (near grazing
incidence the half vectors that reflect wi above the horizon change fast with theta_i: a table
made at the slice centre only has no mass where only the slice's lower elevations reflect above
the horizon, so only the cosine share samples there, with large weights), expressed as a density
over the unit square of h coordinates

    u   = sqrt(theta_h / (pi/2))            (MERL's own warp: cells shrink towards the highlight)
    v   = (phi_h - phi_i + pi) / (2 pi)     (azimuth of h relative to the incident azimuth)

on an ``n_u`` x ``n_v`` grid (mean of ``supersample``^2 points per cell), and samples it as a
piecewise-constant distribution over those cells (marginal over u, then conditional over v: the
tabulated warp of Pharr et al., PBRT 3rd ed. section 13.6.7, here conditioned on theta_i by
slices, as Dupuy & Jakob 2018's measured-BRDF sampler is). Within a cell, h is drawn uniformly in
solid angle (1 - cos theta_h uniform between the row's edges, v uniform), so the density of h is
the cell's probability over its solid angle, bounded everywhere (uniform in u instead would grow
as 1/u^3 towards the normal). A sample h gives wo = reflect(wi, h), with density

    pdf(wo) = P_cell / Omega_cell / (4 |wi . h|),   Omega_cell = 4 pi (s_{a+1} - s_a) / n_v,
    s_a = sin^2(theta_a / 2),  theta_a = (a / n_u)^2 pi/2   (1 - cos theta = 2 sin^2(theta / 2))

(reflection about h has Jacobian 1 / (4 |wi . h|)). The slice used is the nearest to theta_i, the same in sample and
pdf, so the two are consistent by construction. A fraction ``cosine_mix`` of the samples is drawn
by cosine-weighted hemisphere sampling instead (defensive mixture: every direction above the
horizon keeps a positive density, whatever the table missed); ``pdf`` is the mixture's density.

``CosineSampler`` is that fallback alone. Both are numpy; the Mitsuba plugin evaluates the same
tables in Dr.Jit (``brdfz.mitsuba.plugin``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
TWO_PI_SQ = 2.0 * np.pi * np.pi


@dataclass
class SamplerSettings:
    n_theta_i: int = 24
    n_u: int = 64
    n_v: int = 64
    supersample: int = 2
    cosine_mix: float = 0.1
    theta_supersample: int = 3  # incident elevations per slice: its two edges and evenly between


def _frame_angles(wi):
    theta_i = np.arccos(np.clip(wi[:, 2], -1.0, 1.0))
    phi_i = np.arctan2(wi[:, 1], wi[:, 0])
    return theta_i, phi_i


def _half_vector(theta_h, phi_h):
    s = np.sin(theta_h)
    return np.stack([s * np.cos(phi_h), s * np.sin(phi_h), np.cos(theta_h)], axis=-1)


def cosine_pdf(wo) -> np.ndarray:
    return np.clip(np.asarray(wo)[..., 2], 0.0, None) / np.pi


def cosine_sample(u2) -> np.ndarray:
    """Cosine-weighted hemisphere (Malley's method on a uniform disc), u2 (N, 2) in [0, 1)."""
    r = np.sqrt(u2[:, 0])
    phi = 2 * np.pi * u2[:, 1]
    x, y = r * np.cos(phi), r * np.sin(phi)
    return np.stack([x, y, np.sqrt(np.clip(1 - x * x - y * y, 0.0, None))], axis=-1)


class CosineSampler:
    """Cosine-weighted hemisphere sampling: the fallback (and the baseline to beat)."""

    name = "cosine"

    def sample(self, wi, u1, u2):
        wo = cosine_sample(np.asarray(u2, np.float64).reshape(-1, 2))
        return wo, cosine_pdf(wo)

    def pdf(self, wi, wo):
        return cosine_pdf(np.asarray(wo, np.float64).reshape(-1, 3))


class TabulatedSampler:
    """The half-vector warp above, built from any ``Brdf`` (``brdf.eval(wi, wo)``)."""

    name = "tabulated"

    def __init__(self, brdf, settings: SamplerSettings | None = None, slices=None):
        """``slices``: build only these incident-elevation slices (the others sample all cells alike): for a check that looks at a few elevations, not for rendering."""
        s = self.settings = settings or SamplerSettings()
        self.slice_theta = (np.arange(s.n_theta_i) + 0.5) / s.n_theta_i * (np.pi / 2)
        # Row edges as s_a = sin^2(theta_a / 2) (no cancellation near the normal, also in float32)
        # and the solid angle of one cell of each row.
        self.row_s = np.sin((np.arange(s.n_u + 1) / s.n_u) ** 2 * (np.pi / 2) / 2) ** 2
        self.cell_solid_angle = 4 * np.pi * np.diff(self.row_s) / s.n_v
        density = self._tabulate(brdf, slices)  # (T, U, V) integrand density over the (u, v) square
        self.cell_mass = density / (s.n_u * s.n_v)  # mass per cell before normalization
        totals = self.cell_mass.sum(axis=(1, 2))
        # A slice with nothing to sample (all-black material) falls back to a uniform table; the
        # cosine mixture then carries the estimate.
        empty = ~(totals > 0)
        self.cell_mass[empty] = 1.0
        totals[empty] = self.cell_mass[empty].sum(axis=(1, 2))
        self.cell_mass /= totals[:, None, None]
        self.row_mass = self.cell_mass.sum(axis=2)  # (T, U)
        self.marginal_cdf = np.concatenate([np.zeros((s.n_theta_i, 1)), np.cumsum(self.row_mass, axis=1)], axis=1)
        self.marginal_cdf[:, -1] = 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            cond = self.cell_mass / np.where(self.row_mass > 0, self.row_mass, 1.0)[..., None]
        cond[self.row_mass <= 0] = 1.0 / s.n_v
        self.conditional_cdf = np.concatenate([np.zeros(cond.shape[:2] + (1,)), np.cumsum(cond, axis=2)], axis=2)
        self.conditional_cdf[..., -1] = 1.0

    # ---- building
    def _tabulate(self, brdf, slices=None) -> np.ndarray:
        s = self.settings
        k = s.supersample
        off = (np.arange(k) + 0.5) / k
        u = ((np.arange(s.n_u)[:, None] + off[None, :]) / s.n_u).ravel()  # (U k,)
        v = ((np.arange(s.n_v)[:, None] + off[None, :]) / s.n_v).ravel()  # (V k,)
        uu, vv = np.meshgrid(u, v, indexing="ij")
        theta_h = uu.ravel() ** 2 * (np.pi / 2)
        phi_rel = vv.ravel() * 2 * np.pi - np.pi
        h = _half_vector(theta_h, phi_rel)
        jac = TWO_PI_SQ * uu.ravel() * np.sin(theta_h)  # d omega_h / (du dv)
        out = np.zeros((s.n_theta_i, s.n_u, s.n_v))
        width = (np.pi / 2) / s.n_theta_i
        m = max(1, s.theta_supersample)

        def cells_at(ti):
            wi = np.broadcast_to(np.array([np.sin(ti), 0.0, np.cos(ti)]), h.shape)
            dot = np.sum(wi * h, axis=1)
            wo = 2 * dot[:, None] * h - wi
            ok = (dot > 0) & (wo[:, 2] > 0)
            g = np.zeros(h.shape[0])
            if ok.any():
                f = brdf.eval(wi[ok], wo[ok]) @ LUMINANCE
                g[ok] = np.clip(f, 0, None) * wo[ok, 2] * 4 * dot[ok] * jac[ok]
            g[~np.isfinite(g)] = 0.0
            return g.reshape(s.n_u, k, s.n_v, k).mean(axis=(1, 3))

        # The slice serves every theta_i between its edges, and near grazing incidence the set of
        # half vectors that reflect wi above the horizon changes fast with theta_i: a table made at
        # the centre alone has no mass where only a lower theta_i reflects above the horizon, and
        # there only the cosine share would sample (large weights). So the integrand is averaged
        # over m elevations from edge to edge (an edge is shared with the next slice: computed once).
        previous_edge = None
        for t, centre in enumerate(self.slice_theta):
            if slices is not None and t not in slices:
                previous_edge = None
                continue
            if m == 1:
                out[t] = cells_at(centre)
                continue
            parts = [previous_edge if previous_edge is not None else cells_at(t * width)]
            parts += [cells_at(t * width + j / (m - 1) * width) for j in range(1, m)]
            previous_edge = parts[-1]
            out[t] = np.mean(parts, axis=0)
        return out

    def slice_of(self, theta_i) -> np.ndarray:
        s = self.settings
        return np.clip(np.floor(theta_i / (np.pi / 2) * s.n_theta_i), 0, s.n_theta_i - 1).astype(np.int64)

    # ---- sampling and density
    def _table_pdf(self, wi, wo):
        s = self.settings
        theta_i, phi_i = _frame_angles(wi)
        t = self.slice_of(theta_i)
        h = wi + wo
        n = np.linalg.norm(h, axis=1)
        ok = (wo[:, 2] > 0) & (wi[:, 2] > 0) & (n > 1e-12)
        h = h / np.where(n > 0, n, 1.0)[:, None]
        # atan2, not acos: near the highlight (theta_h ~ 1e-5) acos(h.z) loses every digit.
        theta_h = np.arctan2(np.hypot(h[:, 0], h[:, 1]), h[:, 2])
        u = np.sqrt(theta_h / (np.pi / 2))
        v = np.mod((np.arctan2(h[:, 1], h[:, 0]) - phi_i + np.pi) / (2 * np.pi), 1.0)
        a = np.clip(np.floor(u * s.n_u), 0, s.n_u - 1).astype(np.int64)
        b = np.clip(np.floor(v * s.n_v), 0, s.n_v - 1).astype(np.int64)
        dot = np.sum(wi * h, axis=1)
        p_cell = self.cell_mass[t, a, b]
        denom = self.cell_solid_angle[a] * 4 * dot
        with np.errstate(invalid="ignore", divide="ignore"):
            pdf = np.where(ok & (denom > 0), p_cell / np.where(denom > 0, denom, 1.0), 0.0)
        return pdf

    def pdf(self, wi, wo) -> np.ndarray:
        wi = np.asarray(wi, np.float64).reshape(-1, 3)
        wo = np.asarray(wo, np.float64).reshape(-1, 3)
        m = self.settings.cosine_mix
        return (1 - m) * self._table_pdf(wi, wo) + m * cosine_pdf(wo)

    def sample(self, wi, u1, u2):
        """(wo (N, 3), pdf (N,)) for wi (N, 3), u1 (N,) choosing the strategy, u2 (N, 2); pdf 0 = no sample."""
        s = self.settings
        wi = np.asarray(wi, np.float64).reshape(-1, 3)
        u1 = np.asarray(u1, np.float64).ravel()
        u2 = np.asarray(u2, np.float64).reshape(-1, 2)
        theta_i, phi_i = _frame_angles(wi)
        t = self.slice_of(theta_i)
        wo = np.empty_like(wi)
        cos_pick = u1 < s.cosine_mix
        wo[cos_pick] = cosine_sample(u2[cos_pick])
        tab = ~cos_pick
        if tab.any():
            tt, x, y = t[tab], u2[tab, 0], u2[tab, 1]
            cdf = self.marginal_cdf[tt]  # (M, U + 1)
            a = np.clip((cdf[:, 1:] <= x[:, None]).sum(axis=1), 0, s.n_u - 1)
            lo, hi = cdf[np.arange(a.size), a], cdf[np.arange(a.size), a + 1]
            fx = np.clip((x - lo) / np.where(hi > lo, hi - lo, 1.0), 0, 1)
            ccdf = self.conditional_cdf[tt, a]  # (M, V + 1)
            b = np.clip((ccdf[:, 1:] <= y[:, None]).sum(axis=1), 0, s.n_v - 1)
            lo, hi = ccdf[np.arange(b.size), b], ccdf[np.arange(b.size), b + 1]
            fy = np.clip((y - lo) / np.where(hi > lo, hi - lo, 1.0), 0, 1)
            v = (b + fy) / s.n_v
            s_h = self.row_s[a] + fx * (self.row_s[a + 1] - self.row_s[a])
            theta_h = 2 * np.arcsin(np.sqrt(s_h))
            h = _half_vector(theta_h, v * 2 * np.pi - np.pi + phi_i[tab])
            wt = wi[tab]
            wo[tab] = 2 * np.sum(wt * h, axis=1)[:, None] * h - wt
        pdf = self.pdf(wi, wo)
        pdf[wo[:, 2] <= 0] = 0.0
        return wo, pdf

    def arrays(self) -> dict:
        """The tables as flat float32 arrays (what the Dr.Jit side gathers from)."""
        return {"cell_mass": self.cell_mass.astype(np.float32).ravel(),
                "row_s": self.row_s.astype(np.float32),
                "cell_solid_angle": self.cell_solid_angle.astype(np.float32),
                "marginal_cdf": self.marginal_cdf.astype(np.float32).ravel(),
                "conditional_cdf": self.conditional_cdf.astype(np.float32).ravel()}
