"""Measured properties of a BRDF, to judge whether an edit or a blend does what it says.

Every property is computed from f_r itself (point evaluations of the decoder, or lookups in a
decoded MERL table through ``table_brdf``), never from the latent:

- ``albedo``: luminance of the directional albedo a(wo), averaged over the outgoing angles
- ``lobe_width``: half width at half maximum (degrees of theta_h) of the specular peak above the
  diffuse floor, on the profile theta_d = 5 deg, phi_d = 90 deg (90 when there is no peak)
- ``specular_contrast``: log10 of f_r at the peak over f_r at theta_h = 60 deg (same profile)
- ``diffuse_red``: red share r / (r + g + b) of f_r at theta_h = 60 deg, theta_d = 30 deg

Why the lobe width stays the half width at half maximum. The profile is sampled on 401 nodes,
square-root warped (0.0005 deg apart at the peak, 0.4 deg at 80 deg), and the half-maximum point
is interpolated linearly between nodes, so the width is resolved far below the widths measured
(0.03 deg and up): on the benchmark's 33 blends it agrees with a 4,001-node profile to 1.2%
(``benchmarks/latent_editing.py --parts diagnostics``). HWHM is continuous in f except where the
half-maximum level meets a shoulder of a two-scale lobe (a sharp peak on a broader one: the MERL
plastics, metals and phenolics), where it can move between the two scales. That is not what makes
blends of such materials fail the smoothness test: there the decoded peak itself rises and falls
along the latent line (gray-plastic -> brass: f_r at theta_h = 0 of 11.1, 7.5, 8.9, 22.3 at
t = 0.5 ... 0.8). Two continuous alternatives, the half-energy angle of the excess over the floor
(solid-angle weighted) and the half maximum in log, are no more often monotone on those blends
(the same diagnostics), and the half-energy angle reads the slow fall of the diffuse part between
the lobe and the 60-degree floor as lobe (19 deg for gray-plastic, whose highlight is sharp), so
the half width at half maximum, the usual meaning of a lobe's width, is kept.
"""

from __future__ import annotations

import numpy as np

from .albedo import LUMA, directional_albedo

PROFILE_THETA_D = np.radians(5.0)
PROFILE_PHI_D = np.pi / 2
PROFILE_THETA_H = np.radians(80.0) * np.linspace(0.0, 1.0, 401) ** 2  # square-root warp: fine near 0
FLOOR_THETA_H = np.radians(60.0)
DIFFUSE_AT = (np.radians(60.0), np.radians(30.0), np.pi / 2)

PROPERTIES = ("albedo", "lobe_width", "specular_contrast", "diffuse_red")


def _profile(brdf) -> np.ndarray:
    th = PROFILE_THETA_H
    return np.asarray(brdf(th, np.full_like(th, PROFILE_THETA_D), np.full_like(th, PROFILE_PHI_D))) @ LUMA


def lobe_width(brdf) -> float:
    p = _profile(brdf)
    floor = float(np.interp(FLOOR_THETA_H, PROFILE_THETA_H, p))
    peak = float(p[0])
    if not peak > 1.05 * floor:
        return 90.0
    half = floor + 0.5 * (peak - floor)
    below = np.flatnonzero(p < half)
    if below.size == 0:
        return 90.0
    k = int(below[0])
    t0, t1, p0, p1 = PROFILE_THETA_H[k - 1], PROFILE_THETA_H[k], p[k - 1], p[k]
    return float(np.degrees(t0 + (p0 - half) / (p0 - p1) * (t1 - t0)))


def specular_contrast(brdf) -> float:
    p = _profile(brdf)
    floor = float(np.interp(FLOOR_THETA_H, PROFILE_THETA_H, p))
    return float(np.log10(max(float(p[0]), 1e-12) / max(floor, 1e-12)))


def diffuse_red(brdf) -> float:
    f = np.asarray(brdf(*(np.array([v]) for v in DIFFUSE_AT)))[0]
    s = float(f.sum())
    return float(f[0] / s) if s > 0 else 1 / 3


def albedo(brdf) -> float:
    return directional_albedo(brdf).mean_luminance


def measure(brdf, which=PROPERTIES) -> dict:
    fns = {"albedo": albedo, "lobe_width": lobe_width, "specular_contrast": specular_contrast,
           "diffuse_red": diffuse_red}
    return {k: fns[k](brdf) for k in which}


def table_brdf(table):
    """A decoded MerlTable as a function of the angles (MERL's floor lookup; missing -> 0)."""
    from ..brdf import merl_index
    from ..bench.render import lookup_values

    flat = lookup_values(table)

    def brdf(th, td, pd):
        i, j, k = merl_index(th, td, pd)
        return flat[(np.asarray(i) * 90 + j) * 180 + k]

    return brdf
