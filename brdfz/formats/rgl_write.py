"""Writing RGL adaptive-parameterization ``.bsdf`` files (Dupuy & Jakob 2018, "An Adaptive
Parameterization for Efficient Material Acquisition and Rendering") from any isotropic BRDF, for
Mitsuba 3's and pbrt-v4's ``measured`` material. numpy only (``spectral=True`` also needs Mitsuba 3
for its RGB-to-spectrum model). ``brdfz decode --format bsdf`` writes entries through it.

What the readers expect (facts of Mitsuba's ``measured`` plugin, pbrt-v4's ``MeasuredBxDF`` and
``brdfz.formats.rgl``, which reads these files the same way):

* a direction's unit-square coordinates u = sqrt(theta / (pi/2)), v = (phi + pi) / (2 pi);
* ``ndf`` and ``sigma`` (rows = phi, columns = u; 2 equal rows when isotropic): D(theta_m) and the
  projected area sigma(theta_i) = integral of D(m) max(0, m . wi) dm, interpolated bilinearly as
  they are (no normalisation by the readers);
* ``vndf`` (phi_i, theta_i, H, W): per incident direction a density on the (u, v) square of half
  vectors, rows = v (phi_m - phi_i), columns = u (theta_m), interpolated linearly between the
  ``theta_i`` slices; the readers normalise it themselves (Mitsuba's continuous ``Marginal2D``,
  piecewise bilinear, sampled by inversion: marginal over rows, conditional over columns). For
  visible-normal sampling it is D_wi(m) times the Jacobian of the square: D(m) max(0, wi . m) /
  sigma(wi) * 2 pi^2 u sin(theta_m); here each slice is scaled to sum to 1, as in the database;
* ``rgb`` (phi_i, theta_i, 3, h, w) or ``spectra`` (phi_i, theta_i, n_lambda, h, w): the value at
  the *warp inputs* s of the square (``vndf``'s sample space), bilinear in s; the renderer returns
  value(s) * ndf(u_m) / (4 sigma(u_wi)) = f_r cos(theta_o) (the ``jacobian`` flag, always 1 here:
  pbrt-v4 ignores it and always multiplies), so a node stores f_r cos(theta_o) 4 sigma / D at the
  half vector that the forward warp sends the node to;
* ``luminance`` (same grid): the density of the second warp applied before the VNDF when sampling;
  proportional to the luminance of ``rgb`` it makes the sampled density proportional to the
  luminance of f_r cos(theta_o) (the jacobians cancel);
* ``valid``: ``luminance``'s shape bit-packed (``numpy.packbits`` order), 1 = a node whose outgoing
  direction is above the horizon; ``description`` (UTF-8 bytes), ``version`` (u32 1, 0).

How the parameterization is made (the paper's construction, from an evaluator instead of a
measurement):

* The NDF comes from the retro-reflection slice f_r(w, w). In a microfacet model with the
  height-correlated shadowing term (G2(w, w) = G1(w) = cos(theta) / sigma(w)),
  f_r(w, w) = F D(w) / (4 cos(theta) sigma(w)), so D = 4 cos(theta) f_r(w, w) sigma[D] / F: a
  linear eigenproblem (sigma is linear in D) whose positive eigenvector is found by power
  iteration; F is absorbed by the normalisation integral D(m) cos(theta_m) dm = 1 (sigma(0) = 1).
  D is isotropic and piecewise linear in u on the ``ndf`` nodes, and sigma is integrated for that
  piecewise-linear D (closed-form azimuthal integral, trapezoid rule in u on 8 points per node
  interval), so the file is consistent with how the renderer interpolates it.
* ``theta_i`` nodes are equally spaced in sigma (as in the database's files): from sigma(0) = 1 to
  sigma(pi/2); dense where the projected area changes, i.e. where the visible-normal distribution does.
* The ``rgb`` nodes of each slice are the forward-warped h x w grid of the slice's own VNDF warp
  (``brdfz.formats.rgl.Marginal2D``, the same inversion method as Mitsuba's), evaluated through the
  BRDF. The 90 degree slice (its VNDF is its own) holds f_r at 0.5 degrees above the horizon, where
  a reflection can still be evaluated (``GRAZING``; the database's files copy the slice before it,
  which ``GRAZING = None`` does: on a sharp NBRDF table that costs 1.4 dB of rendering PSNR).
* ``spectral``: the RGB values are turned into spectra with Jakob & Hanika's (2019) sigmoid model,
  Mitsuba's own RGB-to-spectrum upsampling (coefficients from ``mitsuba.scalar_rgb.srgb_model_fetch``,
  the spectrum s(lambda) = 1/2 + x / (2 sqrt(1 + x^2)), x = c0 lambda^2 + c1 lambda + c2), scaled by
  the largest channel where that exceeds 1, on 360-830 nm every 5 nm.

What is lost: anything finer than the grids (8 incident elevations, 32 x 32 values per elevation
by default: ``Resolution`` sets more), anisotropy (none in brdfz), reciprocity (the file is
conditioned on wi), colour outside what the RGB-to-spectrum model reproduces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rgl import HALF_PI, Marginal2D, _bilinear, theta2u
from .tensor_file import tensor_file_bytes

__all__ = ["Resolution", "IsotropicNdf", "derive_ndf", "rgl_fields", "rgl_bytes", "entry_rgl_bytes",
           "parse_resolution", "LUMINANCE_WEIGHTS", "WAVELENGTHS"]

LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])  # linear sRGB / Rec. 709 Y
WAVELENGTHS = np.arange(360.0, 830.0 + 1e-9, 5.0)       # nm, what Mitsuba's spectral variants sample
_FINE = 8            # trapezoid points per ndf node interval when integrating sigma
GRAZING = np.radians(0.5)  # the 90-degree slice's values are f_r this far (rad) above the horizon
_RETRO_FLOOR = 1e-4  # retro-reflection clamped to this fraction of its peak (keeps D, and sampling, > 0)


@dataclass(frozen=True)
class Resolution:
    """Grid sizes: ``theta_i`` incident elevations, ``ndf`` nodes of ndf/sigma along u, ``vndf`` the
    H = W of each VNDF slice, ``samples`` the h = w of each rgb/luminance slice. The defaults are
    the database's (8, 128, 128, 32)."""

    theta_i: int = 8
    ndf: int = 128
    vndf: int = 128
    samples: int = 32

    def __post_init__(self):
        for k in ("theta_i", "ndf", "vndf", "samples"):
            v = getattr(self, k)
            if not isinstance(v, (int, np.integer)) or v < 2 or v > 4096:
                raise ValueError(f"resolution {k} must be an integer in [2, 4096], got {v!r}")
        if self.theta_i * self.samples * self.samples > 1 << 22 or self.theta_i * self.vndf ** 2 > 1 << 25:
            raise ValueError(f"resolution {self} is too large")

    def __str__(self):
        return f"{self.theta_i}x{self.ndf}x{self.vndf}x{self.samples}"


def parse_resolution(text: str | None) -> Resolution:
    """'T' , 'TxS' or 'TxNxVxS' (theta_i x ndf x vndf x samples; e.g. '8x128x128x32', the default)."""
    if text is None or text == "":
        return Resolution()
    try:
        parts = [int(p) for p in str(text).lower().split("x")]
    except ValueError:
        raise ValueError(f"resolution {text!r}: expected T, TxS or TxNxVxS (integers), e.g. 8x128x128x32") from None
    if len(parts) == 1:
        return Resolution(theta_i=parts[0])
    if len(parts) == 2:
        return Resolution(theta_i=parts[0], samples=parts[1])
    if len(parts) == 4:
        return Resolution(*parts)
    raise ValueError(f"resolution {text!r}: expected T, TxS or TxNxVxS, e.g. 8x128x128x32")


def _sph(theta, phi):
    """Unit vectors (..., 3) at elevations ``theta`` and azimuths ``phi`` (broadcast)."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, np.float64), np.asarray(phi, np.float64))
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


# ---------------------------------------------------------------------------------------------
# The isotropic NDF and its projected area
# ---------------------------------------------------------------------------------------------

def _azimuthal_integral(theta, theta_m):
    """integral over phi in [0, 2 pi) of max(0, cos t cos tm + sin t sin tm cos phi), broadcast."""
    a = np.cos(theta) * np.cos(theta_m)
    b = np.sin(theta) * np.sin(theta_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi0 = np.arccos(np.clip(-a / b, -1.0, 1.0))
    partial = 2.0 * (a * phi0 + b * np.sin(phi0))
    return np.where(b <= np.abs(a), 2.0 * np.pi * np.maximum(a, 0.0), partial)


class IsotropicNdf:
    """D(theta_m), piecewise linear in u = sqrt(theta_m / (pi/2)) on ``n`` equally spaced u nodes
    (what the readers' bilinear lookup of a (2, n) ``ndf`` table is)."""

    def __init__(self, n: int):
        self.n = int(n)
        self.u = np.linspace(0.0, 1.0, self.n)
        self.theta = self.u ** 2 * HALF_PI
        m = (self.n - 1) * _FINE + 1
        uf = np.linspace(0.0, 1.0, m)
        self._uf = uf
        self._thf = uf ** 2 * HALF_PI
        # linear interpolation of the nodes at the fine points: (m, n)
        pos = uf * (self.n - 1)
        i = np.clip(np.floor(pos).astype(int), 0, self.n - 2)
        t = pos - i
        interp = np.zeros((m, self.n))
        interp[np.arange(m), i] = 1 - t
        interp[np.arange(m), i + 1] += t
        # d omega = sin(theta) d theta d phi, d theta = pi u du; trapezoid weights in u
        w = np.full(m, 1.0 / (m - 1))
        w[0] = w[-1] = 0.5 / (m - 1)
        self._measure = np.sin(self._thf) * np.pi * uf * w  # (m,) per fine point, phi integrated apart
        self._interp = interp
        # integral of D cos(theta_m) d omega = norm @ D
        self.norm = (2.0 * np.pi * np.cos(self._thf) * self._measure) @ interp

    def sigma_matrix(self, theta_i) -> np.ndarray:
        """(len(theta_i), n): sigma(theta_i) = matrix @ D for node values D."""
        theta_i = np.asarray(theta_i, np.float64).reshape(-1, 1)
        k = _azimuthal_integral(theta_i, self._thf[None, :]) * self._measure[None, :]
        return k @ self._interp

    def at(self, D, u):
        """D at u positions (linear in u)."""
        return np.interp(np.clip(u, 0.0, 1.0), self.u, D)


def derive_ndf(retro, n: int = 128, iterations: int = 2000, tol: float = 1e-9):
    """The isotropic NDF of a BRDF from its retro-reflection, the paper's power iteration.

    ``retro(theta)`` -> the luminance of f_r(w, w) at elevations ``theta`` (n,). Returns
    (ndf: IsotropicNdf, D (n,) node values with integral D cos dm = 1, iterations used)."""
    nd = IsotropicNdf(n)
    r = np.nan_to_num(np.asarray(retro(nd.theta), np.float64).reshape(-1), nan=0.0, posinf=0.0)
    if not float(np.max(r[:-1] * np.cos(nd.theta[:-1]))) > 0:
        r = np.ones(n)  # no retro-reflection to speak of: the parameterization of a uniform f_r(w, w)
    # 4 cos(theta) f_r(w, w) = F D / sigma: floored relative to its own peak (f_r(w, w) alone
    # may peak at grazing, where cos(theta) takes it back)
    gain = 4.0 * np.cos(nd.theta) * np.maximum(r, 0.0)
    gain[-1] = 0.0  # theta = pi/2 exactly: cos = 0
    gain = np.maximum(gain, _RETRO_FLOOR * float(np.max(gain)))
    gain[-1] = 0.0
    S = nd.sigma_matrix(nd.theta)
    A = gain[:, None] * S
    D = gain * 1.0
    D /= nd.norm @ D
    used = 0
    for used in range(1, iterations + 1):
        nxt = A @ D
        nxt /= nd.norm @ nxt
        delta = float(np.max(np.abs(nxt - D)) / max(float(np.max(nxt)), 1e-300))
        D = nxt
        if delta < tol:
            break
    return nd, D, used


def _theta_i_nodes(nd: IsotropicNdf, D, count: int):
    """``count`` elevations from 0 to pi/2 equally spaced in sigma (the database's choice)."""
    fine = np.linspace(0.0, HALF_PI, 1025)
    sig = nd.sigma_matrix(fine) @ D
    sig = np.minimum.accumulate(sig)  # monotone (it is, up to rounding)
    target = np.linspace(sig[0], sig[-1], count)
    theta = np.interp(-target, -sig, fine)
    theta[0], theta[-1] = 0.0, HALF_PI
    return np.maximum.accumulate(theta)


# ---------------------------------------------------------------------------------------------
# The file's fields
# ---------------------------------------------------------------------------------------------

def _luminance(rgb, axis=-1):
    return np.tensordot(np.moveaxis(rgb, axis, -1), LUMINANCE_WEIGHTS, axes=([-1], [0]))


def rgl_fields(eval_fr, description: str = "", resolution: Resolution | None = None,
               spectral: bool = False) -> dict:
    """The fields of an isotropic RGL ``.bsdf`` for ``eval_fr(wi, wo) -> (N, 3) f_r`` (unit local
    directions (N, 3), normal +z; wi is the direction the file is conditioned on), in the
    database's order. ``spectral``: ``spectra`` and ``wavelengths`` instead of ``rgb``."""
    res = resolution or Resolution()

    def fr(wi, wo):
        out = np.asarray(eval_fr(wi, wo), np.float64).reshape(-1, 3)
        return np.maximum(np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0), 0.0)

    def retro(theta):
        w = _sph(np.minimum(theta, HALF_PI - 1e-6), np.zeros_like(theta))
        return _luminance(fr(w, w))

    nd, D, _ = derive_ndf(retro, res.ndf)
    theta_i = _theta_i_nodes(nd, D, res.theta_i)
    theta_i32 = theta_i.astype(np.float32)
    phi_i32 = np.zeros(1, np.float32)

    ndf32 = np.repeat(D.astype(np.float32)[None, :], 2, axis=0)
    u_wi_nodes = nd.u
    sigma = nd.sigma_matrix(u_wi_nodes ** 2 * HALF_PI) @ D
    sigma32 = np.repeat(sigma.astype(np.float32)[None, :], 2, axis=0)

    # VNDF slices: rows = v (phi_m - phi_i), columns = u (theta_m)
    H = W = res.vndf
    uu = np.linspace(0.0, 1.0, W)
    vv = np.linspace(0.0, 1.0, H)
    th_m = uu ** 2 * HALF_PI
    ph_m = (2.0 * vv - 1.0) * np.pi
    m = _sph(th_m[None, :], ph_m[:, None])                           # (H, W, 3)
    d_m = nd.at(D, uu)[None, :] * (2.0 * np.pi ** 2) * uu[None, :] * np.sin(th_m)[None, :]
    T = res.theta_i
    vndf = np.zeros((1, T, H, W))
    for t, th in enumerate(theta_i32.astype(np.float64)):
        wi = _sph(np.array(th), np.array(0.0))
        vis = np.maximum(m @ wi, 0.0)
        sl = d_m * vis
        vndf[0, t] = sl / max(float(sl.sum()), 1e-300)
    vndf32 = vndf.astype(np.float32)

    # rgb / luminance at the forward-warped nodes of each slice
    h = w = res.samples
    jj, ii = np.meshgrid(np.linspace(0.0, 1.0, w), np.linspace(0.0, 1.0, h))
    gx, gy = jj.ravel(), ii.ravel()
    zeros1 = [np.zeros(1), np.zeros(1)]
    rgb = np.zeros((1, T, 3, h, w))
    valid = np.zeros((1, T, h, w), bool)
    ndf64, sigma64 = ndf32.astype(np.float64), sigma32.astype(np.float64)
    for t, th in enumerate(theta_i32.astype(np.float64)):
        if t == T - 1 and T > 1 and GRAZING is None:  # the database's way: the slice before's values
            rgb[0, t], valid[0, t] = rgb[0, t - 1], valid[0, t - 1]
            continue
        warp = Marginal2D(vndf32[0, t][None, None], zeros1)
        zero = np.zeros(gx.size)
        u_m, v_m, _ = warp.sample(gx, gy, [zero, zero])
        wm = _sph(u_m ** 2 * HALF_PI, (2.0 * v_m - 1.0) * np.pi)
        th_eval = min(th, HALF_PI - GRAZING) if GRAZING is not None else th
        wi = np.broadcast_to(_sph(np.array(th_eval), np.array(0.0)), wm.shape)
        wo = 2.0 * np.sum(wm * wi, axis=1, keepdims=True) * wm - wi
        up = wo[:, 2] > 0
        wo_n = wo / np.linalg.norm(wo, axis=1, keepdims=True)
        fc = fr(wi, wo_n) * np.maximum(wo_n[:, 2:3], 0.0)
        d_here = _bilinear(ndf64, u_m, v_m)
        s_here = float(_bilinear(sigma64, np.array([theta2u(th)]), np.array([0.5]))[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            val = np.where((d_here > 0)[:, None] & up[:, None], fc * (4.0 * s_here) / d_here[:, None], 0.0)
        rgb[0, t] = val.T.reshape(3, h, w)
        valid[0, t] = up.reshape(h, w)
    rgb32 = rgb.astype(np.float32)
    # sampling: luminance x the VNDF warp's density = luminance(f_r cos theta_o) x the Jacobians
    lum = np.maximum(_luminance(rgb32.astype(np.float64), axis=2), 0.0)
    lum32 = lum.astype(np.float32)

    fields = {
        "version": np.array([1, 0], np.uint32),
        "description": np.frombuffer(description.encode("utf-8"), np.uint8).copy(),
        "phi_i": phi_i32,
        "theta_i": theta_i32,
        "sigma": sigma32,
        "ndf": ndf32,
        "vndf": vndf32,
        "luminance": lum32,
    }
    if spectral:
        fields["wavelengths"] = WAVELENGTHS.astype(np.float32)
        fields["spectra"] = rgb_to_spectra(rgb32, WAVELENGTHS).astype(np.float32)
    else:
        fields["rgb"] = rgb32
    fields["jacobian"] = np.array([1], np.uint8)
    fields["valid"] = np.packbits(valid.ravel())
    return fields


def rgb_to_spectra(rgb: np.ndarray, wavelengths) -> np.ndarray:
    """(..., 3, h, w) linear sRGB -> (..., n_lambda, h, w) spectra by Jakob & Hanika's model
    (Mitsuba's coefficient table), scaled by the largest channel where it exceeds 1."""
    from ..mitsuba.variants import import_mitsuba

    mi = import_mitsuba()
    model = mi.scalar_rgb
    c = np.moveaxis(np.maximum(np.asarray(rgb, np.float64), 0.0), -3, -1)  # (..., h, w, 3)
    flat = c.reshape(-1, 3)
    scale = np.maximum(flat.max(axis=1), 1.0)
    unit = np.clip(flat / scale[:, None], 0.0, 1.0)
    # many nodes share a colour (zeros below the horizon): fetch each distinct one once
    uniq, inv = np.unique(unit.astype(np.float32), axis=0, return_inverse=True)
    coeff = np.array([list(model.srgb_model_fetch(model.Color3f(*map(float, q)))) for q in uniq], np.float64)
    coeff = coeff[inv.reshape(-1)]
    lam = np.asarray(wavelengths, np.float64)
    x = coeff[:, 0:1] * lam[None, :] ** 2 + coeff[:, 1:2] * lam[None, :] + coeff[:, 2:3]
    s = 0.5 + x / (2.0 * np.sqrt(1.0 + x * x))
    s = s * scale[:, None]
    s[~(flat.max(axis=1) > 0)] = 0.0
    out = s.reshape(c.shape[:-1] + (lam.size,))
    return np.moveaxis(out, -1, -3)


def rgl_bytes(eval_fr, description: str = "", resolution: Resolution | None = None,
              spectral: bool = False) -> bytes:
    """The bytes of an RGL ``.bsdf`` file for ``eval_fr`` (see ``rgl_fields``)."""
    return tensor_file_bytes(rgl_fields(eval_fr, description, resolution, spectral))


def entry_evaluator(entry, model: str | None = None, progress=None):
    """``eval_fr(wi, wo)`` of a ``brdfz.api.Entry``, as ``Entry.eval`` and the ``brdfz`` Mitsuba plugin
    evaluate it: a mainnet entry's own network, a latent entry's decoded table interpolated
    trilinearly. ``model`` and ``progress``: as for ``Entry.merl_table``."""
    if entry.kind == "latent":
        from ..render.material import TableBrdf

        return TableBrdf(entry.merl_table(model=model, progress=progress), "latent", name=entry.name).eval
    return entry.eval


def entry_description(entry) -> str:
    from .. import __version__

    return f"{entry.name} (brdfz {__version__}, {entry.kind} entry, RGL adaptive parameterization)"


def entry_rgl_bytes(entry, resolution: Resolution | None = None, spectral: bool = False,
                    model: str | None = None, progress=None) -> bytes:
    """An archive entry (``brdfz.api.Entry``) as the bytes of an RGL ``.bsdf`` file."""
    return rgl_bytes(entry_evaluator(entry, model, progress), entry_description(entry), resolution, spectral)
