"""The energy check (the paper's Eq. 17): directional albedo a(wo) = int f_r(wi, wo) cos theta_i dwi.

A physically plausible BRDF reflects at most what it receives: a(wo) <= 1 for every outgoing
direction and channel. The integral is a fixed quadrature over the half vector h, so that a sharp
specular peak (narrow in theta_h) is sampled as well as a diffuse floor:

    wi = 2 (wo.h) h - wo,   dwi = 4 (wo.h) dwh,   dwh = sin theta_h dtheta_h dphi_h

with theta_h = (pi/2) u^2 (MERL's square-root warp: dense near the peak), midpoints in u and in
phi_h over [0, 2 pi). By isotropy wo lies in the xz-plane at polar angles ``THETA_O``; the check
reports the maximum over those angles and the three channels. Each entry costs
len(THETA_O) * N_U * N_PHI point evaluations of the decoder (2,304 by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import dirs_to_rusinkiewicz

THETA_O_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0)
N_U = 16
N_PHI = 16
LUMA = np.array([0.2126, 0.7152, 0.0722])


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
    rgb: np.ndarray  # (T, 3) a(wo) per channel

    @property
    def max(self) -> float:
        return float(self.rgb.max())

    @property
    def argmax_theta_o(self) -> float:
        return float(self.theta_o_deg[int(np.argmax(self.rgb.max(axis=1)))])

    @property
    def mean_luminance(self) -> float:
        """Luminance of a(wo) averaged over the outgoing angles (a brightness measure)."""
        return float(np.mean(self.rgb @ LUMA))

    @property
    def plausible(self) -> bool:
        return self.max <= 1.0

    def to_dict(self) -> dict:
        return {"albedo_max": round(self.max, 4), "albedo_max_theta_o_deg": self.argmax_theta_o,
                "albedo_rgb_at_max": [round(float(v), 4) for v in self.rgb[int(np.argmax(self.rgb.max(axis=1)))]]}


def directional_albedo(brdf, theta_o_deg=THETA_O_DEG, n_u: int = N_U, n_phi: int = N_PHI) -> Albedo:
    """a(wo) per channel of ``brdf(theta_h, theta_d, phi_d) -> (N, 3) f_r`` at each theta_o."""
    q = quadrature(theta_o_deg, n_u, n_phi)
    live = q.weight > 0
    f = np.zeros((q.size, 3))
    f[live] = np.asarray(brdf(q.theta_h[live], q.theta_d[live], q.phi_d[live]), np.float64)
    f = np.nan_to_num(f, nan=0.0, posinf=1e30)
    a = (f * q.weight[:, None]).reshape(q.n_wo, -1, 3).sum(axis=1)
    return Albedo(tuple(float(t) for t in theta_o_deg), a)


def entry_albedo(entry, archive=None) -> Albedo:
    """The albedo of a latent or mainnet archive entry (latent: its model must be available)."""
    from ..archive import LatentEntry, MainnetEntry, mainnet_brdf
    from ..errors import BrdfzError

    if isinstance(entry, MainnetEntry):
        layers = entry.stored_layers()
        return directional_albedo(lambda a, b, c: mainnet_brdf(layers, a, b, c))
    if isinstance(entry, LatentEntry):
        from .space import space_for_entry

        return directional_albedo(space_for_entry(entry, archive).entry_brdf(entry))
    raise BrdfzError(f"entry {entry.name!r} ({entry.kind}) is not a BRDF")


def energy_warning(name: str, albedo: Albedo) -> str | None:
    """The warning text for a physically implausible material (a > 1), or None."""
    if albedo.plausible:
        return None
    return (f"entry {name!r} reflects more energy than it receives: directional albedo "
            f"{albedo.max:.3f} > 1 at theta_o = {albedo.argmax_theta_o:g} deg (physically implausible)")


def energy_info(entry, archive=None) -> dict:
    """``brdfz info`` fields of a BRDF entry: albedo_max and where; null with the reason if the
    entry's model is not available or cannot be run (info describes any readable archive)."""
    from ..errors import BrdfzError

    try:
        return entry_albedo(entry, archive).to_dict()
    except BrdfzError as e:
        return {"albedo_max": None, "albedo_unavailable": e.message}
    except Exception as e:  # e.g. an embedded model that ONNX Runtime cannot load
        why = (str(e).strip().splitlines() or [type(e).__name__])[-1][:200]
        return {"albedo_max": None, "albedo_unavailable": f"cannot evaluate the model: {why}"}


def energy_line(d: dict) -> str:
    """One line of ``brdfz info`` text for the fields of :func:`energy_info`."""
    if d.get("albedo_max") is None:
        return f"not computed ({d.get('albedo_unavailable', 'model unavailable')})"
    flag = " (> 1: reflects more than it receives)" if d["albedo_max"] > 1 else ""
    return f"max directional albedo {d['albedo_max']:.3f} at theta_o {d['albedo_max_theta_o_deg']:g} deg{flag}"
