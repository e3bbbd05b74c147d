"""An interpolated MERL table: f_r at any (wi, wo), trilinear in MERL's own index space.

The 90 x 90 x 180 bins of a MERL table stand for their centres (spec/FORMAT.md section 11) in the
coordinates ``u_h = sqrt(theta_h / (pi/2))``, ``u_d = theta_d / (pi/2)``, ``u_p = phi_d / pi``.
Lookups interpolate linearly between the 8 nearest centres in those coordinates: clamped at the
theta edges, periodic in phi_d (period pi, reciprocity), and **weighted by validity**: corners
without a value (missing bins, i.e. below the horizon at their centre) drop out and the others are
renormalised, so the surface keeps its value up to the horizon instead of fading into the missing
bins. ``nearest=True`` is MERL's own floor lookup (``brdfz.brdf.merl_index``).

The same array (:func:`padded_table`: phi padded by one wrapped bin on each side, RGB premultiplied
by a validity channel) feeds the Dr.Jit texture of the Mitsuba plugin, whose linear filter with
clamping computes exactly :func:`lookup`.
"""

from __future__ import annotations

import numpy as np

from ..brdf import MERL_SCALE, MerlTable, N_PD, N_TD, N_TH

PADDED_SHAPE = (N_TH, N_TD, N_PD + 2, 4)


def padded_table(table: MerlTable) -> np.ndarray:
    """(90, 90, 182, 4) float32: premultiplied f_r (1/sr) and validity (1/0), phi_d wrapped by one bin."""
    stored = table.stored
    valid = np.all(stored >= 0, axis=-1) & np.all(np.isfinite(stored), axis=-1)
    rgb = np.where(valid[..., None], stored * MERL_SCALE, 0.0)
    core = np.concatenate([rgb, valid[..., None].astype(np.float64)], axis=-1)
    out = np.concatenate([core[:, :, -1:], core, core[:, :, :1]], axis=2)
    return np.ascontiguousarray(out, dtype=np.float32)


def texture_coords(theta_h, theta_d, phi_d):
    """Angles -> texture coordinates in [0, 1] (x: padded phi_d axis, y: theta_d, z: theta_h).

    Texel ``m`` of an axis of ``n`` texels has its centre at ``(m + 0.5) / n`` (Dr.Jit's convention).
    """
    th = np.clip(np.asarray(theta_h, np.float64), 0.0, np.pi / 2)
    z = np.sqrt(th / (np.pi / 2))
    y = np.asarray(theta_d, np.float64) / (np.pi / 2)
    pd = np.mod(np.asarray(phi_d, np.float64), np.pi)
    x = (pd / np.pi * N_PD + 1.0) / (N_PD + 2)
    return x, y, z


def _axis(c, n):
    """Continuous texel coordinate -> (index0, index1, weight1), clamped (Dr.Jit's linear + clamp)."""
    f = c * n - 0.5
    i0 = np.floor(f)
    w = f - i0
    i0 = i0.astype(np.int64)
    return np.clip(i0, 0, n - 1), np.clip(i0 + 1, 0, n - 1), w


def lookup(padded: np.ndarray, theta_h, theta_d, phi_d, nearest: bool = False) -> np.ndarray:
    """f_r (N, 3) at Rusinkiewicz angles (no horizon test: see :class:`TableBrdf`)."""
    x, y, z = (np.ravel(a) for a in texture_coords(theta_h, theta_d, phi_d))
    nz, ny, nx = padded.shape[:3]
    if nearest:
        iz = np.clip(np.floor(z * nz).astype(np.int64), 0, nz - 1)
        iy = np.clip(np.floor(y * ny).astype(np.int64), 0, ny - 1)
        ix = np.clip(np.floor(x * nx).astype(np.int64), 0, nx - 1)
        acc = padded[iz, iy, ix].astype(np.float64)
    else:
        z0, z1, wz = _axis(z, nz)
        y0, y1, wy = _axis(y, ny)
        x0, x1, wx = _axis(x, nx)
        acc = np.zeros((x.size, 4))
        for iz, fz in ((z0, 1 - wz), (z1, wz)):
            for iy, fy in ((y0, 1 - wy), (y1, wy)):
                for ix, fx in ((x0, 1 - wx), (x1, wx)):
                    acc += padded[iz, iy, ix] * (fz * fy * fx)[:, None]
    w = acc[:, 3:4]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(w > 1e-6, acc[:, :3] / np.where(w > 1e-6, w, 1.0), 0.0)
