"""Sphere renders under directional lights drawn from an environment map; PSNR and table error.

Protocol (see ``benchmarks/PROTOCOL.md``): a unit sphere seen by an orthographic camera from
azimuth 180 degrees (world -X, looking towards +X), image up = world +Z, image right = world -Y;
``resolution`` x ``resolution`` pixels, one sample at each pixel centre, pixels whose centre is
inside the disc are the sphere's. Outgoing radiance at a pixel is
    L = sum_l f(w_l, w_o) E_l max(0, n . w_l)
over the envmap's median-cut lights (direction w_l, irradiance E_l; no shadowing on a convex
sphere). f is looked up in the MERL table with MERL's floor lookup (``merl_index``), exactly the
same way for the reference and for every reconstruction; entries missing in the *reference* table
contribute 0 to both. All geometry (bins hit, cosine weights) is computed once per
(envmap, lights, resolution), so a render is one gather and three bincounts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..brdf import MERL_SCALE, MerlTable, merl_grid_angles, merl_index
from ..geometry import cos_terms, dirs_to_rusinkiewicz
from .envmap import Envmap, direction_to_pixel

DEFAULT_RESOLUTION = 128
DEFAULT_LIGHTS = 512

CAMERA_FORWARD = np.array([1.0, 0.0, 0.0])  # the camera sits at -X and looks towards +X
CAMERA_UP = np.array([0.0, 0.0, 1.0])
CAMERA_RIGHT = np.cross(CAMERA_FORWARD, CAMERA_UP)  # = -Y


@dataclass
class Sphere:
    """Visible sphere pixels of an orthographic view."""

    resolution: int
    mask: np.ndarray  # (R, R) bool
    normals: np.ndarray  # (P, 3) world normals of the masked pixels (row-major order)

    @classmethod
    def create(cls, resolution: int = DEFAULT_RESOLUTION) -> "Sphere":
        r = int(resolution)
        c = (np.arange(r) + 0.5) / r * 2 - 1
        x = c[None, :]  # image right
        y = -c[:, None]  # image up (row 0 at the top)
        rr = x * x + y * y
        mask = rr < 1.0
        xs, ys = np.broadcast_to(x, mask.shape)[mask], np.broadcast_to(y, mask.shape)[mask]
        zs = np.sqrt(1.0 - xs * xs - ys * ys)  # towards the camera
        n = xs[:, None] * CAMERA_RIGHT + ys[:, None] * CAMERA_UP - zs[:, None] * CAMERA_FORWARD
        return cls(r, mask, n / np.linalg.norm(n, axis=1, keepdims=True))

    @property
    def wo(self) -> np.ndarray:
        return -CAMERA_FORWARD

    def image(self, values: np.ndarray) -> np.ndarray:
        """(P, 3) pixel values -> (R, R, 3) image, 0 outside the sphere."""
        out = np.zeros(self.mask.shape + (3,))
        out[self.mask] = values
        return out


def _local_frames(n: np.ndarray):
    """Tangent, bitangent for unit normals (P, 3) (any frame: the BRDFs are isotropic)."""
    helper = np.where(np.abs(n[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    t = np.cross(helper, n)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(n, t)


class LitSphere:
    """A sphere lit by an envmap's lights: precomputed bins and weights for every (pixel, light)."""

    def __init__(self, envmap: Envmap, resolution: int = DEFAULT_RESOLUTION, n_lights: int = DEFAULT_LIGHTS):
        self.envmap = envmap
        self.sphere = Sphere.create(resolution)
        self.lights = envmap.lights(n_lights)
        n = self.sphere.normals
        t, b = _local_frames(n)
        wo = self.sphere.wo
        wo_l = np.stack([t @ wo, b @ wo, n @ wo], axis=-1)  # (P, 3)
        pix, idx, coef = [], [], []
        for li, (wl, e) in enumerate(zip(self.lights.directions, self.lights.irradiance)):
            ci = n @ wl
            lit = np.nonzero((ci > 0) & (wo_l[:, 2] > 0))[0]
            if lit.size == 0:
                continue
            wi_l = np.stack([t[lit] @ wl, b[lit] @ wl, ci[lit]], axis=-1)
            th, td, pd = dirs_to_rusinkiewicz(wi_l, wo_l[lit])
            i, j, k = merl_index(th, td, pd)
            pix.append(lit.astype(np.int32))
            idx.append(((i * 90 + j) * 180 + k).astype(np.int32))
            coef.append(ci[lit, None] * e[None, :])
        pix = np.concatenate(pix) if pix else np.zeros(0, np.int32)
        idx = np.concatenate(idx) if idx else np.zeros(0, np.int32)
        coef = np.concatenate(coef) if coef else np.zeros((0, 3))
        order = np.lexsort((idx, pix))  # pixel-major: each pixel's terms are one contiguous run
        self.pix, self.idx, self.coef = pix[order], idx[order], np.ascontiguousarray(coef[order])
        self._starts = np.flatnonzero(np.r_[True, self.pix[1:] != self.pix[:-1]]) if pix.size else self.pix
        self._lit_pixels = self.pix[self._starts]
        self.n_pixels = int(self.sphere.mask.sum())

    @property
    def n_terms(self) -> int:
        return int(self.idx.size)

    def radiance(self, table, reference_valid: np.ndarray | None = None) -> np.ndarray:
        """(P, 3) outgoing radiance of the sphere's pixels.

        ``table``: a MerlTable, or the (1458000, 3) f_r array of :func:`lookup_values` (reuse it when
        rendering one table under several envmaps).
        """
        flat = table if isinstance(table, np.ndarray) else lookup_values(table, reference_valid)
        vals = flat.take(self.idx, axis=0)
        vals *= self.coef
        out = np.zeros((self.n_pixels, 3))
        if self._starts.size:
            out[self._lit_pixels] = np.add.reduceat(vals, self._starts, axis=0)
        return out

    def render(self, table, reference_valid: np.ndarray | None = None) -> np.ndarray:
        """(R, R, 3) linear HDR image (float64), 0 outside the sphere."""
        return self.sphere.image(self.radiance(table, reference_valid))


def lookup_values(table: MerlTable, reference_valid: np.ndarray | None = None) -> np.ndarray:
    """The table as the renderer reads it: (1458000, 3) f_r, 0 where missing (in it or in the reference)."""
    flat = table.stored.reshape(-1, 3) * MERL_SCALE
    ok = np.all(table.stored.reshape(-1, 3) >= 0, axis=1)
    if reference_valid is not None:
        ok &= np.asarray(reference_valid).reshape(-1)
    ok &= np.all(np.isfinite(flat), axis=1)
    flat[~ok] = 0.0
    return flat


class ReferenceScorer:
    """Rendering PSNR of candidate tables against one reference table, per scene (the bench's
    comparison: the reference rendered once, bins the reference lacks left out on both sides)."""

    def __init__(self, reference: MerlTable, scenes: list):
        self.valid, self.scenes = reference.valid, scenes
        flat = lookup_values(reference)
        self.images = [s.render(flat) for s in scenes]

    def psnrs(self, table: MerlTable, digits: int = 3) -> list:
        flat = lookup_values(table, self.valid)
        return [round(psnr(r, s.render(flat), s.sphere.mask), digits) for r, s in zip(self.images, self.scenes)]


def mirror_image(envmap: Envmap, resolution: int = DEFAULT_RESOLUTION) -> np.ndarray:
    """A perfect mirror sphere: each pixel shows the envmap pixel in the reflected direction.

    Used to check the orientation convention by eye (and in tests): the centre of the sphere
    reflects the direction towards the camera (azimuth 180 degrees), its top the zenith.
    """
    s = Sphere.create(resolution)
    n, wo = s.normals, s.wo
    r = 2.0 * (n @ wo)[:, None] * n - wo
    v, u = direction_to_pixel(r, *envmap.shape)
    return s.image(envmap.pixels[v, u].astype(np.float64))


def psnr(reference: np.ndarray, test: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB on linear HDR values over ``mask`` pixels, peak = the reference's maximum there."""
    ref = np.asarray(reference, dtype=np.float64)
    tst = np.asarray(test, dtype=np.float64)
    if mask is not None:
        ref, tst = ref[mask], tst[mask]
    peak = float(ref.max())
    mse = float(np.mean((ref - tst) ** 2))
    if mse == 0.0:
        return float("inf")
    if peak <= 0:
        return float("-inf")
    return 10.0 * np.log10(peak * peak / mse)


_COS_I: np.ndarray | None = None


def _cos_theta_i() -> np.ndarray:
    global _COS_I
    if _COS_I is None:
        ci, _ = cos_terms(*merl_grid_angles())
        _COS_I = np.clip(ci, 0, None)[..., None]
        _COS_I.setflags(write=False)
    return _COS_I


def table_rmse(reference: MerlTable, test: MerlTable) -> float:
    """RMSE of log(1 + f cos theta_i) over the reference's valid entries (all channels).

    cos theta_i is taken at the bin centres; entries the test table lacks count as f = 0.
    """
    v = reference.valid
    ci = _cos_theta_i()
    a = np.log1p(np.clip(reference.stored * MERL_SCALE, 0, None) * ci)[v]
    tb = test.stored * MERL_SCALE
    tb = np.where(test.valid[..., None] & np.isfinite(tb), np.clip(tb, 0, None), 0.0)
    b = np.log1p(tb * ci)[v]
    return float(np.sqrt(np.mean((a - b) ** 2)))
