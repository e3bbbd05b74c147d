"""Direction conventions: local shading frame with the normal along +z.

Rusinkiewicz (1998) half/difference angles of an isotropic BRDF are (theta_h, theta_d, phi_d);
phi_h is irrelevant by isotropy. Reciprocity (swapping wi and wo) maps phi_d -> phi_d + pi, which
is why MERL stores phi_d in [0, pi) only.
"""

from __future__ import annotations

import numpy as np

HALF_PI = np.pi / 2


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rot_z(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([c * x - s * y, s * x + c * y, z], axis=-1)


def _rot_y(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([c * x + s * z, y, -s * x + c * z], axis=-1)


def dirs_to_rusinkiewicz(wi: np.ndarray, wo: np.ndarray):
    """(wi, wo) unit vectors (..., 3) -> (theta_h, theta_d, phi_d) with phi_d in [0, 2 pi).

    The trig-free form of spec/FORMAT.md section 10: angles only from atan2 of well-scaled pairs,
    and wi's part across h taken as (wi - wo) / 2, which has no cancellation where wi ~ wo (acos of
    h.z or of wi.h near 1 loses half the digits, and more when |wi| is not exactly 1). wi == wo
    gives theta_d = 0, phi_d = 0; h on the normal gives phi_h = 0.
    """
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    h = _normalize(wi + wo)
    r = np.hypot(h[..., 0], h[..., 1])  # sin theta_h
    theta_h = np.arctan2(r, h[..., 2])
    safe = np.where(r > 0, r, 1.0)
    c = np.where(r > 0, h[..., 0] / safe, 1.0)  # cos phi_h
    s = np.where(r > 0, h[..., 1] / safe, 0.0)  # sin phi_h
    p = 0.5 * (wi - wo)
    tx = c * p[..., 0] + s * p[..., 1]  # rotate_z(p, -phi_h), then rotate_y(., -theta_h)
    dx = h[..., 2] * tx - r * p[..., 2]
    dy = -s * p[..., 0] + c * p[..., 1]
    theta_d = np.arctan2(np.hypot(dx, dy), np.sum(wi * h, axis=-1))
    phi_d = np.mod(np.arctan2(dy, dx), 2 * np.pi)
    return theta_h, theta_d, phi_d


def rusinkiewicz_to_dirs(theta_h, theta_d, phi_d, phi_h=0.0):
    """(theta_h, theta_d, phi_d[, phi_h]) -> (wi, wo) unit vectors (..., 3)."""
    theta_h, theta_d, phi_d, phi_h = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (theta_h, theta_d, phi_d, phi_h))
    )
    d = np.stack(
        [np.sin(theta_d) * np.cos(phi_d), np.sin(theta_d) * np.sin(phi_d), np.cos(theta_d)], axis=-1
    )
    wi = _rot_z(_rot_y(d, theta_h), phi_h)
    h = np.stack(
        [np.sin(theta_h) * np.cos(phi_h), np.sin(theta_h) * np.sin(phi_h), np.cos(theta_h)], axis=-1
    )
    wo = 2.0 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    return wi, wo


def cos_terms(theta_h, theta_d, phi_d):
    """cos(theta_i), cos(theta_o) for Rusinkiewicz angles (without building full vectors).

    With phi_h = 0: wi_z = -sin th sin td cos pd + cos th cos td, and wo = 2 (wi.h) h - wi gives
    wo_z = sin th sin td cos pd + cos th cos td.
    """
    a = np.cos(theta_h) * np.cos(theta_d)
    b = np.sin(theta_h) * np.sin(theta_d) * np.cos(phi_d)
    return a - b, a + b


MEAN_COS_FLOOR = 1e-3


def mean_cosine(cos_i, cos_o):
    """max((cos theta_i + cos theta_o) / 2, 0.001): the mean cosine of spec correction kind 2, the
    form f_r * mc in which the released NP model learned RGL/EPFL materials."""
    return np.clip(0.5 * (cos_i + cos_o), MEAN_COS_FLOOR, None)


def mean_cos(theta_h, theta_d, phi_d):
    """:func:`mean_cosine` at Rusinkiewicz angles."""
    return mean_cosine(*cos_terms(theta_h, theta_d, phi_d))
