"""Physical plausibility as a path tracer sees it: the energy of an entry down to grazing angles,
and the weights its own importance sampling gives there.

**Energy** (the white furnace, the paper's Eq. 17): the directional albedo
``rho(wo) = int f_r(wi, wo) cos theta_i dwi`` of a BRDF that reflects no more than it receives is
at most 1 for every ``wo`` and channel. The integral is taken over the half vector ``h``
(``wi = 2 (wo.h) h - wo``, ``dwi = 4 (wo.h) dwh``), with ``theta_h = (pi/2) u^2`` (MERL's warp:
the nodes crowd where specular peaks are), midpoints in ``u`` and in ``phi_h``: importance
sampling of a peak at ``h = n`` by a deterministic rule, so that a sharp lobe is resolved at
every ``wo`` and the estimate does not depend on a seed. ``wo`` runs down to 89.9 degrees: a
path tracer reaches those on every silhouette, and it is where a fitted network, with no data to
hold it, invents energy (``f_r`` grows as ``expm1^4`` of an unbounded output).

**Fireflies**: a path tracer weights each sample by ``f_r cos theta_o / pdf``. With a sampler
that follows ``f_r`` the weights stay near the albedo; where ``f_r`` changes faster than the
sampler's tables (within a slice of incident elevation, near grazing), single samples carry
weights thousands of times the albedo and show as isolated bright pixels. :func:`sample_weights`
draws the samples of the tabulated sampler the renderers use (``brdfz.render.sampler``, the one
the Mitsuba plugin evaluates) at grazing incidence and reports the largest luminance weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import dirs_to_rusinkiewicz

LUMA = np.array([0.2126, 0.7152, 0.0722])
THETA_O_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0)  # the interior angles of the edit space
GRAZING_THETA_O_DEG = (0.0, 20.0, 40.0, 60.0, 70.0, 80.0, 85.0, 88.0, 89.0, 89.5, 89.9)
N_U = 16
N_PHI = 16
CHECK_N_U = 48  # nodes of the energy check: its estimate moves < 1% from 48 to 128 on sharp peaks
CHECK_N_PHI = 48
ENERGY_TOLERANCE = 0.05  # the quadrature's own error on sharp lobes at grazing wo, with a margin
FIREFLY_COS_I = (0.3, 0.1, 0.03, 0.01, 0.003, 0.001)  # incident elevations of the firefly check
FIREFLY_SAMPLES = 4096  # per incident direction
FIREFLY_LIMIT = 8.0  # the largest luminance weight f cos / pdf allowed, in units of max(1, albedo)


@dataclass(frozen=True)
class Quadrature:
    theta_h: np.ndarray  # (T * M,) Rusinkiewicz angles of every (wo, node) pair
    theta_d: np.ndarray
    phi_d: np.ndarray
    weight: np.ndarray  # (T * M,) cos theta_i * dwi (0 where wi is below the horizon)
    n_wo: int

    @property
    def size(self) -> int:
        return int(self.weight.size)


_CACHE: dict = {}


def quadrature(theta_o_deg=THETA_O_DEG, n_u: int = N_U, n_phi: int = N_PHI) -> Quadrature:
    key = (tuple(float(t) for t in theta_o_deg), int(n_u), int(n_phi))
    if key in _CACHE:
        return _CACHE[key]
    u = (np.arange(n_u) + 0.5) / n_u
    th = 0.5 * np.pi * u * u
    dth = np.pi * u / n_u  # d theta_h = pi u du
    ph = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    dwh = (np.sin(th) * dth)[:, None] * (2 * np.pi / n_phi) * np.ones_like(PH)
    h = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], -1).reshape(-1, 3)
    dwh = dwh.reshape(-1)
    parts = []
    for to in np.radians(key[0]):
        wo = np.array([np.sin(to), 0.0, np.cos(to)])
        oh = h @ wo
        wi = 2 * oh[:, None] * h - wo
        ok = (oh > 0) & (wi[:, 2] > 0)
        w = np.where(ok, wi[:, 2] * 4 * np.clip(oh, 0, None) * dwh, 0.0)
        wi_safe = np.where(ok[:, None], wi, np.array([0.0, 0.0, 1.0]))
        wo_all = np.broadcast_to(wo, wi.shape)
        a, b, c = dirs_to_rusinkiewicz(wi_safe / np.linalg.norm(wi_safe, axis=1, keepdims=True), wo_all)
        parts.append((a, b, c, w))
    q = Quadrature(*(np.concatenate([p[i] for p in parts]) for i in range(4)), n_wo=len(key[0]))
    _CACHE[key] = q
    return q


@dataclass(frozen=True)
class Albedo:
    theta_o_deg: tuple  # the outgoing polar angles
    rgb: np.ndarray  # (T, 3) rho(wo) per channel

    @property
    def max(self) -> float:
        return float(self.rgb.max())

    @property
    def argmax_theta_o(self) -> float:
        return float(self.theta_o_deg[int(np.argmax(self.rgb.max(axis=1)))])

    @property
    def mean_luminance(self) -> float:
        """Luminance of rho(wo) averaged over the outgoing angles (a brightness measure)."""
        return float(np.mean(self.rgb @ LUMA))

    @property
    def plausible(self) -> bool:
        return self.max <= 1.0

    def to_dict(self) -> dict:
        return {"albedo_max": round(self.max, 4), "albedo_max_theta_o_deg": self.argmax_theta_o,
                "albedo_rgb_at_max": [round(float(v), 4) for v in self.rgb[int(np.argmax(self.rgb.max(axis=1)))]]}


def directional_albedo(brdf, theta_o_deg=THETA_O_DEG, n_u: int = N_U, n_phi: int = N_PHI) -> Albedo:
    """rho(wo) per channel of ``brdf(theta_h, theta_d, phi_d) -> (N, 3) f_r`` at each theta_o."""
    q = quadrature(theta_o_deg, n_u, n_phi)
    live = q.weight > 0
    f = np.zeros((q.size, 3))
    with np.errstate(all="ignore"):
        f[live] = np.asarray(brdf(q.theta_h[live], q.theta_d[live], q.phi_d[live]), np.float64)
    f = np.nan_to_num(f, nan=1e30, posinf=1e30)  # a NaN is no evidence of plausibility
    a = (f * q.weight[:, None]).reshape(q.n_wo, -1, 3).sum(axis=1)
    return Albedo(tuple(float(t) for t in theta_o_deg), a)


def grazing_albedo(brdf) -> Albedo:
    """The energy check's albedo: ``wo`` from the normal down to 89.9 degrees."""
    return directional_albedo(brdf, GRAZING_THETA_O_DEG, CHECK_N_U, CHECK_N_PHI)


def energy_limit(reference: Albedo | None) -> np.ndarray:
    """(T,) the largest albedo an entry may have at each angle: 1, or the input's own albedo where
    the measured data exceeds 1, plus the tolerance."""
    ones = np.ones(len(GRAZING_THETA_O_DEG))
    if reference is None:
        return ones + ENERGY_TOLERANCE
    return np.maximum(ones, reference.rgb.max(axis=1)) * (1 + ENERGY_TOLERANCE)


def firefly_slices(settings=None) -> set:
    """The incident-elevation slices of a ``TabulatedSampler`` that the firefly check samples."""
    from .sampler import SamplerSettings

    n = (settings or SamplerSettings()).n_theta_i
    return {min(int(np.arccos(c) / (np.pi / 2) * n), n - 1) for c in FIREFLY_COS_I}


def sample_weights(eval_fn, sampler, cos_i=FIREFLY_COS_I, n: int = FIREFLY_SAMPLES, seed: int = 0) -> np.ndarray:
    """(len(cos_i),) the largest luminance weight ``lum(f_r) cos theta_o / pdf`` of ``n`` samples of
    ``sampler`` at each incident elevation (``eval_fn(wi, wo) -> (N, 3)``, unit vectors)."""
    rng = np.random.default_rng(seed)
    out = np.zeros(len(cos_i))
    for k, c in enumerate(cos_i):
        wi = np.broadcast_to(np.array([np.sqrt(1 - c * c), 0.0, c]), (n, 3))
        u1, u2 = rng.random(n), rng.random((n, 2))
        wo, pdf = sampler.sample(wi, u1, u2)
        ok = (pdf > 0) & (wo[:, 2] > 0)
        if not ok.any():
            continue
        with np.errstate(all="ignore"):
            f = np.asarray(eval_fn(wi[ok], wo[ok]), np.float64) @ LUMA
            w = f * wo[ok, 2] / pdf[ok]
        out[k] = float(np.nan_to_num(w, nan=np.inf, posinf=np.inf).max())
    return out


@dataclass(frozen=True)
class Plausibility:
    """The verdict of the checks on one candidate."""

    albedo: Albedo
    limit: np.ndarray  # (T,) the albedo allowed at each angle
    max_weight: float | None  # the firefly check's largest weight (None: not run)
    weight_limit: float | None

    @property
    def energy_ok(self) -> bool:
        return bool(np.all(self.albedo.rgb.max(axis=1) <= self.limit))

    @property
    def fireflies_ok(self) -> bool:
        return self.max_weight is None or self.max_weight <= self.weight_limit

    @property
    def ok(self) -> bool:
        return self.energy_ok and self.fireflies_ok

    def reason(self) -> str:
        if not self.energy_ok:
            return (f"directional albedo {self.albedo.max:.3g} at theta_o {self.albedo.argmax_theta_o:g} deg "
                    f"(limit {float(self.limit[int(np.argmax(self.albedo.rgb.max(axis=1)))]):.3g})")
        if not self.fireflies_ok:
            return f"sample weight {self.max_weight:.3g} at grazing incidence (limit {self.weight_limit:.3g})"
        return "plausible"

    def to_dict(self) -> dict:
        d = {"albedo_max": round(self.albedo.max, 4), "albedo_max_theta_o_deg": self.albedo.argmax_theta_o}
        if self.max_weight is not None:
            d["max_sample_weight"] = float(f"{self.max_weight:.4g}")
        return d


def check(angle_fn, reference: Albedo | None = None, eval_fn=None, sampler=None) -> Plausibility:
    """Both checks on a BRDF: ``angle_fn(theta_h, theta_d, phi_d)`` for the energy, and, with
    ``sampler``, the sampler's weights of ``eval_fn(wi, wo)`` at grazing incidence."""
    albedo = grazing_albedo(angle_fn)
    limit = energy_limit(reference)
    if sampler is None or eval_fn is None:
        return Plausibility(albedo, limit, None, None)
    weight_limit = FIREFLY_LIMIT * max(1.0, float(limit.max()))
    if not np.all(albedo.rgb.max(axis=1) <= limit):  # no point sampling what already fails
        return Plausibility(albedo, limit, None, weight_limit)
    return Plausibility(albedo, limit, float(sample_weights(eval_fn, sampler).max()), weight_limit)
