"""RGL / EPFL material database ``.bsdf`` reader (Dupuy & Jakob 2018, "An Adaptive Parameterization
for Efficient Material Acquisition and Rendering"), isotropic RGB files only. numpy only.

The container is a ``tensor_file`` (``brdfz.formats.tensor_file``).

Evaluation follows the database's reference reader (powitacq) and Mitsuba's ``measured`` plugin
(facts only; this is an independent vectorized implementation):

* unit-square mapping of a direction: u = sqrt(theta / (pi/2)), v = (phi + pi) / (2 pi);
* for (wi, wo) above the surface: wm = normalize(wi + wo), u_wm = (u(theta_m), v(phi_m - phi_i))
  (isotropic: phi relative to phi_i, wrapped into [0, 1));
* ``sample = invert(VNDF warp | phi_i, theta_i)(u_wm)``: the VNDF is a piecewise-bilinear density on
  an H x W grid (x = theta axis, the last array axis; y = phi axis) sampled by the inversion method
  (marginal over rows, then conditional over columns) -- "Marginal2D" -- and interpolated linearly
  over the (phi_i, theta_i) parameter grid;
* ``rgb`` (per channel, per (phi_i, theta_i) slice, an h x w grid over that same unit square of
  warp *inputs*) is bilinearly interpolated at ``sample`` (and linearly over phi_i / theta_i);
* value = max(rgb, 0) * ndf(u_wm) / (4 sigma(u_wi)) (when the file's ``jacobian`` flag is set), which
  is f_r * cos(theta_o) with wi the direction the file is conditioned on (Mitsuba convention: wi
  points towards the camera/sensor). ``eval_fr`` divides by cos(theta_o) to return f_r.

The file's native sampling pattern is, for each (phi_i, theta_i) of its grid, the h x w grid of
``rgb`` nodes pushed through the *forward* VNDF warp to half vectors wm, with wo = reflect(wi, wm);
``observations`` returns exactly those samples (no resampling).

Validity mask: ``valid`` is a big-endian bit-packed (numpy ``packbits`` order) boolean array of
``luminance``'s shape. In some database files its polarity is inverted (the set bits are exactly the
samples with zero luminance, i.e. the unmeasured ones); see ``RglBsdf.valid_mask``.
"""

from __future__ import annotations

import os

import numpy as np

from ..brdf import MerlTable, Observations
from ..errors import FormatError, UnsupportedError
from ..geometry import dirs_to_rusinkiewicz, rusinkiewicz_to_dirs
from .tensor_file import parse_tensor_file

__all__ = ["RglBsdf", "Marginal2D", "parse_tensor_file", "read_rgl"]

HALF_PI = np.pi / 2
_CHUNK = 1 << 16


# ---------------------------------------------------------------------------------------------
# Marginal2D-style warps (vectorized)
# ---------------------------------------------------------------------------------------------

def _find_interval(values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Index i (clamped to [0, n-2]) with values[i] <= x < values[i+1]."""
    i = np.searchsorted(values, x, side="right") - 1
    return np.clip(i, 0, max(values.size - 2, 0))


def _safe_div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        out = a / b
    return np.where(b != 0, out, 0.0)


class _ParamGrid:
    """Multilinear interpolation weights over the (phi_i, theta_i) parameter grid of a warp.

    Slices are stored with phi_i as the slower axis: slice = p * T + t.
    """

    def __init__(self, param_values):
        self.values = [np.asarray(v, dtype=np.float64) for v in param_values]
        self.sizes = [v.size for v in self.values]
        strides, s = [], 1
        for n in reversed(self.sizes):
            strides.append(s)
            s *= n
        self.strides = list(reversed(strides))
        self.n_slices = s

    def corners(self, params):
        """params: list of (N,) arrays -> (slices (N, K) int64, weights (N, K) float64)."""
        n = np.asarray(params[0]).size
        slices = np.zeros((n, 1), dtype=np.int64)
        weights = np.ones((n, 1))
        for values, stride, p in zip(self.values, self.strides, params):
            if values.size == 1:
                continue
            p = np.asarray(p, dtype=np.float64).ravel()
            i = _find_interval(values, p)
            p0, p1 = values[i], values[i + 1]
            w1 = np.clip(_safe_div(p - p0, p1 - p0), 0.0, 1.0)
            slices = np.concatenate([slices + i[:, None] * stride, slices + (i[:, None] + 1) * stride], axis=1)
            weights = np.concatenate([weights * (1.0 - w1)[:, None], weights * w1[:, None]], axis=1)
        return slices, weights


def _lookup(flat: np.ndarray, slice_size: int, slices, weights, idx):
    """sum_k weights[:, k] * flat[slices[:, k] * slice_size + idx] (idx (N,) or (N, M))."""
    if idx.ndim == 1:
        return np.einsum("nk,nk->n", weights, flat[slices * slice_size + idx[:, None]])
    return np.einsum("nk,nkm->nm", weights, flat[(slices * slice_size)[:, :, None] + idx[:, None, :]])


class Marginal2D:
    """Piecewise-bilinear 2-D density on a ``res_y x res_x`` grid over [0, 1]^2 (x = last axis),
    conditioned on parameters; inversion-method warp (marginal over rows, conditional over columns).
    ``data`` has shape ``(*param_sizes, res_y, res_x)``.
    """

    def __init__(self, data: np.ndarray, param_values):
        data = np.asarray(data, dtype=np.float64)
        self.grid = _ParamGrid(param_values)
        self.ny, self.nx = data.shape[-2:]
        d = data.reshape(self.grid.n_slices, self.ny, self.nx)
        cond = np.zeros_like(d)
        cond[:, :, 1:] = np.cumsum(0.5 * (d[:, :, :-1] + d[:, :, 1:]), axis=2)
        marg = np.zeros((d.shape[0], self.ny))
        rows = cond[:, :, -1]
        marg[:, 1:] = np.cumsum(0.5 * (rows[:, :-1] + rows[:, 1:]), axis=1)
        norm = _safe_div(1.0, marg[:, -1])
        self.data = (d * norm[:, None, None]).ravel()
        self.cond = (cond * norm[:, None, None]).ravel()
        self.marg = (marg * norm[:, None]).ravel()
        self.slice_size = self.ny * self.nx
        self.inv_patch = float((self.nx - 1) * (self.ny - 1))

    def invert(self, pos_x, pos_y, params):
        """Positions in [0, 1]^2 -> the uniform sample that ``sample`` maps there, and the pdf."""
        sl, w = self.grid.corners(params)
        nx, ny = self.nx, self.ny
        sx = np.asarray(pos_x, dtype=np.float64) * (nx - 1)
        sy = np.asarray(pos_y, dtype=np.float64) * (ny - 1)
        px = np.clip(np.floor(sx), 0, nx - 2).astype(np.int64)
        py = np.clip(np.floor(sy), 0, ny - 2).astype(np.int64)
        fx, fy = sx - px, sy - py
        i00 = py * nx + px
        v = _lookup(self.data, self.slice_size, sl, w, np.stack([i00, i00 + 1, i00 + nx, i00 + nx + 1], 1))
        c0 = (1 - fy) * v[:, 0] + fy * v[:, 2]
        c1 = (1 - fy) * v[:, 1] + fy * v[:, 3]
        pdf = (1 - fx) * c0 + fx * c1
        cc = _lookup(self.cond, self.slice_size, sl, w,
                     np.stack([i00, i00 + nx, py * nx + nx - 1, py * nx + 2 * nx - 1], 1))
        x = fx * (c0 + 0.5 * fx * (c1 - c0)) + (1 - fy) * cc[:, 0] + fy * cc[:, 1]
        r0, r1 = cc[:, 2], cc[:, 3]
        x = _safe_div(x, (1 - fy) * r0 + fy * r1)
        m0 = _lookup(self.marg, ny, sl, w, py)
        y = fy * (r0 + 0.5 * fy * (r1 - r0)) + m0
        return x, y, pdf * self.inv_patch

    def sample(self, u_x, u_y, params):
        """Uniform samples in [0, 1]^2 -> positions in [0, 1]^2 distributed like the density, and pdf."""
        eps = float(np.float32(1.0) - np.float32(0.999999940395355225))
        ux = np.clip(np.asarray(u_x, dtype=np.float64), eps, 1 - eps)
        uy = np.clip(np.asarray(u_y, dtype=np.float64), eps, 1 - eps)
        sl, w = self.grid.corners(params)
        nx, ny = self.nx, self.ny
        # marginal over rows
        marg = _lookup(self.marg, ny, sl, w, np.broadcast_to(np.arange(ny), (ux.size, ny)))
        row = np.clip(np.sum(marg < uy[:, None], axis=1) - 1, 0, ny - 2)
        uy = uy - np.take_along_axis(marg, row[:, None], 1)[:, 0]
        rr = _lookup(self.cond, self.slice_size, sl, w, np.stack([row * nx + nx - 1, row * nx + 2 * nx - 1], 1))
        r0, r1 = rr[:, 0], rr[:, 1]
        t = _solve_linear_pdf(r0, r1, uy)
        # conditional over columns
        ux = ux * ((1 - t) * r0 + t * r1)
        cols = row[:, None] * nx + np.arange(nx)[None, :]
        cond = (1 - t)[:, None] * _lookup(self.cond, self.slice_size, sl, w, cols) \
            + t[:, None] * _lookup(self.cond, self.slice_size, sl, w, cols + nx)
        col = np.clip(np.sum(cond < ux[:, None], axis=1) - 1, 0, nx - 2)
        ux = ux - np.take_along_axis(cond, col[:, None], 1)[:, 0]
        i00 = row * nx + col
        v = _lookup(self.data, self.slice_size, sl, w, np.stack([i00, i00 + 1, i00 + nx, i00 + nx + 1], 1))
        c0 = (1 - t) * v[:, 0] + t * v[:, 2]
        c1 = (1 - t) * v[:, 1] + t * v[:, 3]
        s = _solve_linear_pdf(c0, c1, ux)
        pdf = ((1 - s) * c0 + s * c1) * self.inv_patch
        return (col + s) / (nx - 1), (row + t) / (ny - 1), pdf


def _solve_linear_pdf(a0, a1, y):
    """t in [0, 1] with integral_0^t (a0 + (a1 - a0) s) ds = y (the inversion step of Marginal2D).

    powitacq solves the quadratic as (a0 - sqrt(a0^2 - 2 y (a0 - a1))) / (a0 - a1), switching to
    the linear solution when a0 ~ a1; the rationalized form below is the same root, stable everywhere.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        t = 2.0 * y / (a0 + np.sqrt(np.maximum(a0 * a0 + 2.0 * y * (a1 - a0), 0.0)))
    return np.clip(np.nan_to_num(t, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def _bilinear(grid2d: np.ndarray, x, y):
    """Plain bilinear interpolation of a (ny, nx) node grid over [0, 1]^2 (x = last axis)."""
    ny, nx = grid2d.shape
    sx = np.asarray(x, dtype=np.float64) * (nx - 1)
    sy = np.asarray(y, dtype=np.float64) * (ny - 1)
    px = np.clip(np.floor(sx), 0, nx - 2).astype(np.int64)
    py = np.clip(np.floor(sy), 0, ny - 2).astype(np.int64)
    fx, fy = sx - px, sy - py
    g = grid2d
    return ((1 - fy) * ((1 - fx) * g[py, px] + fx * g[py, px + 1])
            + fy * ((1 - fx) * g[py + 1, px] + fx * g[py + 1, px + 1]))


# ---------------------------------------------------------------------------------------------
# Directions
# ---------------------------------------------------------------------------------------------

def _theta_phi(v: np.ndarray):
    theta = np.arctan2(np.hypot(v[..., 0], v[..., 1]), v[..., 2])
    phi = np.arctan2(v[..., 1], v[..., 0])
    return theta, phi


def theta2u(theta):
    return np.sqrt(np.clip(theta, 0, None) / HALF_PI)


def phi2u(phi):
    return (phi + np.pi) / (2 * np.pi)


def _sph(theta, phi):
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


# ---------------------------------------------------------------------------------------------
# The BSDF
# ---------------------------------------------------------------------------------------------

class RglBsdf:
    """An isotropic RGB RGL ``.bsdf`` material.

    Attributes: ``theta_i`` (T,), ``phi_i`` (P,) radians; ``rgb`` (P, T, 3, h, w); ``vndf``
    (P, T, H, W); ``ndf``, ``sigma`` 2-D; ``luminance`` (P, T, h, w); ``valid_mask`` (P, T, h, w)
    bool (polarity-corrected, see ``mask_inverted``); ``description``; ``name``; ``jacobian``.
    """

    def __init__(self, fields: dict, path: str = "<bytes>", name: str = ""):
        self.path = path
        self.name = name
        self.fields = fields
        self._validate()

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_bytes(cls, data: bytes, path: str = "<bytes>", name: str = "") -> "RglBsdf":
        return cls(parse_tensor_file(data, path=path), path=path, name=name)

    @classmethod
    def from_file(cls, path: str) -> "RglBsdf":
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError as e:
            raise FormatError(f"cannot read: {e.strerror}", path) from None
        return cls.from_bytes(data, path=path, name=os.path.splitext(os.path.basename(path))[0])

    # -- validation ----------------------------------------------------------------------------
    def _field(self, name: str, ndim: int | None = None) -> np.ndarray:
        """A floating-point field as float64, checked for rank, emptiness and finiteness."""
        f = self.fields.get(name)
        if f is None:
            raise FormatError(f"missing field {name!r}", self.path)
        if ndim is not None and f.ndim != ndim:
            raise FormatError(f"field {name!r} must be {ndim}-D, has shape {f.shape}", self.path)
        if f.dtype.kind != "f":
            raise FormatError(f"field {name!r} has dtype {f.dtype}, expected floating point", self.path)
        if f.size == 0:
            raise FormatError(f"field {name!r} is empty", self.path)
        f = f.astype(np.float64)
        if not np.all(np.isfinite(f)):
            bad = int(np.count_nonzero(~np.isfinite(f)))
            raise FormatError(f"field {name!r} holds {bad} NaN/inf values", self.path)
        return f

    def _validate(self):
        p = self.path
        phi_i = self._field("phi_i", 1)
        if phi_i.size > 2:
            raise UnsupportedError(
                f"anisotropic RGL material ({phi_i.size} phi_i entries) is not supported (isotropic only)", p
            )
        if "rgb" not in self.fields:
            if "spectra" in self.fields or "wavelengths" in self.fields:
                raise UnsupportedError("spectral RGL material (spectra/wavelengths, no rgb) is not supported; "
                                       "use the *_rgb.bsdf file", p)
            raise FormatError("missing field 'rgb'", p)
        theta_i = self._field("theta_i", 1)
        if np.any(np.diff(theta_i) <= 0) or theta_i[0] < 0 or theta_i[-1] > HALF_PI + 1e-4:
            raise FormatError("theta_i must increase strictly within [0, pi/2]", p)
        if phi_i.size == 2 and not phi_i[1] > phi_i[0]:
            raise FormatError("phi_i must increase strictly", p)
        n_p, n_t = phi_i.size, theta_i.size
        ndf = self._field("ndf", 2)
        sigma = self._field("sigma", 2)
        vndf = self._field("vndf", 4)
        lum = self._field("luminance", 4)
        rgb = self._field("rgb", 5)
        for name, a in (("ndf", ndf), ("sigma", sigma)):
            if min(a.shape) < 2:
                raise FormatError(f"field {name!r} must be at least 2 x 2, has shape {a.shape}", p)
        if vndf.shape[:2] != (n_p, n_t) or min(vndf.shape[2:]) < 2:
            raise FormatError(f"vndf shape {vndf.shape} does not match phi_i x theta_i = {(n_p, n_t)} x H x W", p)
        if lum.shape[:2] != (n_p, n_t) or min(lum.shape[2:]) < 2:
            raise FormatError(f"luminance shape {lum.shape} does not match phi_i x theta_i = {(n_p, n_t)} x h x w", p)
        if rgb.shape != (n_p, n_t, 3) + lum.shape[2:]:
            raise FormatError(f"rgb shape {rgb.shape} is not {(n_p, n_t, 3) + lum.shape[2:]}", p)
        if np.any(vndf < 0) or np.any(ndf < 0) or np.any(sigma <= 0):
            raise FormatError("negative vndf/ndf or non-positive sigma values", p)
        jac = self.fields.get("jacobian")
        if jac is not None:
            if jac.dtype.kind not in "ui" or jac.size != 1:
                raise FormatError(f"field 'jacobian' must be one integer, has {jac.dtype} {jac.shape}", p)
            self.jacobian = bool(jac.ravel()[0])
        else:
            self.jacobian = True
        desc = self.fields.get("description")
        self.description = bytes(desc).decode("utf-8", "replace") if desc is not None and desc.dtype == np.uint8 else ""

        n_samples = lum.size
        valid = self.fields.get("valid")
        if valid is not None:
            if valid.dtype != np.uint8 or valid.size != (n_samples + 7) // 8:
                raise FormatError(f"field 'valid' must be {(n_samples + 7) // 8} bytes of packed bits "
                                  f"(luminance has {n_samples} samples), has {valid.dtype} {valid.shape}", p)
            mask = np.unpackbits(valid.ravel(), count=n_samples).reshape(lum.shape).astype(bool)
        else:
            mask = np.ones(lum.shape, dtype=bool)
        # Polarity check: measured samples have non-zero luminance. Some database files carry the
        # complement (set bits exactly where luminance is zero); use whichever polarity agrees.
        measured = lum > 0
        agree = int(np.count_nonzero(mask == measured))
        self.mask_inverted = valid is not None and agree < n_samples - agree
        self.valid_mask = ~mask if self.mask_inverted else mask

        self.phi_i, self.theta_i = phi_i, theta_i
        self.ndf, self.sigma, self.vndf, self.luminance, self.rgb = ndf, sigma, vndf, lum, rgb
        params = [phi_i, theta_i]
        self._vndf_warp = Marginal2D(vndf, params)
        self._rgb_grid = _ParamGrid(params)
        self._rgb_flat = rgb.ravel()
        self._rgb_slice = 3 * lum.shape[2] * lum.shape[3]

    # -- evaluation ----------------------------------------------------------------------------
    @property
    def isotropic(self) -> bool:
        return True

    @property
    def native_shape(self):
        """(phi_i, theta_i, h, w): the native sampling pattern (before horizon/mask filtering)."""
        return self.luminance.shape

    def _rgb_at(self, x, y, phi_i, theta_i):
        """Bilinear interpolation of the rgb grids at warp-input positions (x, y), (N, 3)."""
        h, w = self.luminance.shape[2:]
        sl, wt = self._rgb_grid.corners([phi_i, theta_i])
        sx, sy = x * (w - 1), y * (h - 1)
        px = np.clip(np.floor(sx), 0, w - 2).astype(np.int64)
        py = np.clip(np.floor(sy), 0, h - 2).astype(np.int64)
        fx, fy = sx - px, sy - py
        i00 = py * w + px
        ch = np.arange(3) * (h * w)
        out = np.zeros((x.size, 3))
        for di, ww in ((0, (1 - fx) * (1 - fy)), (1, fx * (1 - fy)), (w, (1 - fx) * fy), (w + 1, fx * fy)):
            out += ww[:, None] * _lookup(self._rgb_flat, self._rgb_slice, sl, wt, (i00 + di)[:, None] + ch[None, :])
        return out

    def _factor(self, u_wm, v_wm, u_wi, v_wi):
        if not self.jacobian:
            return np.ones_like(u_wm)
        return _bilinear(self.ndf, u_wm, v_wm) / (4.0 * _bilinear(self.sigma, u_wi, v_wi))

    def eval_cos(self, wi, wo) -> np.ndarray:
        """powitacq's ``eval(wi, wo)``: f_r * cos(theta_o), (..., 3); 0 below the horizon."""
        wi = np.asarray(wi, dtype=np.float64)
        wo = np.asarray(wo, dtype=np.float64)
        shape = np.broadcast_shapes(wi.shape, wo.shape)
        if shape[-1:] != (3,):
            raise ValueError("directions must have shape (..., 3)")
        wi = np.broadcast_to(wi, shape).reshape(-1, 3)
        wo = np.broadcast_to(wo, shape).reshape(-1, 3)
        out = np.zeros((wi.shape[0], 3))
        for s in range(0, wi.shape[0], _CHUNK):
            out[s:s + _CHUNK] = self._eval_cos_chunk(wi[s:s + _CHUNK], wo[s:s + _CHUNK])
        return out.reshape(shape[:-1] + (3,))

    def _eval_cos_chunk(self, wi, wo):
        out = np.zeros((wi.shape[0], 3))
        wi = wi / np.linalg.norm(wi, axis=-1, keepdims=True)
        wo = wo / np.linalg.norm(wo, axis=-1, keepdims=True)
        ok = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        if not np.any(ok):
            return out
        wi, wo = wi[ok], wo[ok]
        wm = wi + wo
        wm /= np.linalg.norm(wm, axis=-1, keepdims=True)
        theta_i, phi_i = _theta_phi(wi)
        theta_m, phi_m = _theta_phi(wm)
        u_wi, v_wi = theta2u(theta_i), phi2u(phi_i)
        u_wm = theta2u(theta_m)
        v_wm = phi2u(phi_m - phi_i)
        v_wm = v_wm - np.floor(v_wm)
        x, y, _ = self._vndf_warp.invert(u_wm, v_wm, [phi_i, theta_i])
        f = np.maximum(self._rgb_at(x, y, phi_i, theta_i), 0.0)
        out[ok] = f * self._factor(u_wm, v_wm, u_wi, v_wi)[:, None]
        return out

    def eval_fr(self, wi, wo) -> np.ndarray:
        """f_r (1/sr), (..., 3), for direction pairs (wi = the file's conditioning direction)."""
        wo_arr = np.asarray(wo, dtype=np.float64)
        fc = self.eval_cos(wi, wo)
        cz = np.broadcast_to(wo_arr[..., 2] / np.linalg.norm(wo_arr, axis=-1), fc.shape[:-1])
        return np.where(cz[..., None] > 0, _safe_div(fc, np.maximum(cz, 0)[..., None]), 0.0)

    def eval_rusinkiewicz(self, theta_h, theta_d, phi_d) -> np.ndarray:
        """f_r (N, 3) at Rusinkiewicz angles (phi_h = 0)."""
        wi, wo = rusinkiewicz_to_dirs(theta_h, theta_d, phi_d)
        return self.eval_fr(wi.reshape(-1, 3), wo.reshape(-1, 3))

    # -- native samples ------------------------------------------------------------------------
    def native_samples(self):
        """All native sample pairs: (wi, wo, wm, f_r, keep) arrays over the flattened (P, T, h, w)
        pattern; f_r from the stored rgb node values (clamped at 0) times ndf / (4 sigma) / cos(theta_o);
        ``keep`` = both directions above the horizon and the (polarity-corrected) mask bit set."""
        n_p, n_t, h, w = self.luminance.shape
        jj, ii = np.meshgrid(np.arange(w) / (w - 1), np.arange(h) / (h - 1))
        gx, gy = jj.ravel(), ii.ravel()
        wis, wos, wms, frs = [], [], [], []
        for p in range(n_p):
            for t in range(n_t):
                phi_i = np.full(gx.size, self.phi_i[p])
                theta_i = np.full(gx.size, self.theta_i[t])
                # sample() builds (n, max(H, W)) temporaries: chunk so that they stay small
                step = max(1, (1 << 21) // max(self._vndf_warp.nx, self._vndf_warp.ny))
                parts = [self._vndf_warp.sample(gx[s:s + step], gy[s:s + step],
                                                [phi_i[s:s + step], theta_i[s:s + step]])
                         for s in range(0, gx.size, step)]
                u_wm = np.concatenate([q[0] for q in parts])
                v_wm = np.concatenate([q[1] for q in parts])
                theta_m = u_wm ** 2 * HALF_PI
                phi_m = (2 * v_wm - 1) * np.pi + phi_i
                wm = _sph(theta_m, phi_m)
                wi = _sph(theta_i, phi_i)
                wo = 2.0 * np.sum(wm * wi, axis=1, keepdims=True) * wm - wi
                stored = self.rgb[p, t].reshape(3, -1).T
                fc = np.maximum(stored, 0) * self._factor(u_wm, v_wm, theta2u(theta_i), phi2u(phi_i))[:, None]
                with np.errstate(divide="ignore", invalid="ignore"):
                    fr = fc / wo[:, 2:3]
                wis.append(wi), wos.append(wo), wms.append(wm), frs.append(fr)
        wi, wo, wm, fr = (np.concatenate(a) for a in (wis, wos, wms, frs))
        keep = (wi[:, 2] > 0) & (wo[:, 2] > 0) & self.valid_mask.ravel()
        fr = np.where(keep[:, None], fr, 0.0)
        return wi, wo, wm, fr, keep

    def observations(self) -> Observations:
        """f_r at the file's own sampling pattern (below-horizon and masked samples dropped), with
        the file's interpolation (``eval_rusinkiewicz``) as the observations' ``interpolant``."""
        wi, wo, _, fr, keep = self.native_samples()
        th, td, pd = dirs_to_rusinkiewicz(wi[keep], wo[keep])
        return Observations(th, td, pd, fr[keep], name=self.name, source_format="rgl",
                            interpolant=self.eval_rusinkiewicz, eval_cos=self.eval_cos)

    # -- dense table ---------------------------------------------------------------------------
    def to_merl_table(self, progress=None) -> MerlTable:
        """Dense MERL table at the bin centres (phi_h = 0), via ``eval_fr``."""
        return MerlTable.from_function(self.eval_rusinkiewicz, name=self.name, chunk=1 << 17, progress=progress)


def read_rgl(path: str) -> RglBsdf:
    return RglBsdf.from_file(path)
