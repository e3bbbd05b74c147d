"""Sphere renderings from point evaluations of a BRDF: thumbnails and rendering PSNR.

The project's renderer (``brdfz.bench.render``) looks f_r up in a full MERL table; a latent
decoder of the released size (400 x 6) takes seconds per table. Here the same scene (the
orthographic sphere of ``brdfz.bench.render.Sphere`` under median-cut lights of an envmap,
L = sum_l f(w_l, w_o) E_l max(0, n.w_l)) is rendered by evaluating f_r only at the (pixel,
light) pairs the image needs: a 48 x 48 sphere under 8 lights of the default envmap is 9,661
evaluations (only the lit pairs; 95% of ``brdfz explore``'s time is these decoder calls).
"""

from __future__ import annotations

import numpy as np

from ..bench.envmap import Envmap, default_envmap
from ..bench.png import png_bytes, tonemap
from ..bench.render import Sphere, _local_frames, psnr
from ..geometry import dirs_to_rusinkiewicz

THUMB_RESOLUTION = 48
THUMB_LIGHTS = 8
COMPARE_RESOLUTION = 64
COMPARE_LIGHTS = 16


class PointSphere:
    """A lit sphere whose radiance needs f_r at ``n_points`` Rusinkiewicz angle triples."""

    def __init__(self, envmap: Envmap | None = None, resolution: int = THUMB_RESOLUTION,
                 n_lights: int = THUMB_LIGHTS):
        envmap = envmap or default_envmap()
        self.sphere = Sphere.create(resolution)
        lights = envmap.lights(n_lights)
        n = self.sphere.normals
        t, b = _local_frames(n)
        wo = self.sphere.wo
        wo_l = np.stack([t @ wo, b @ wo, n @ wo], axis=-1)
        pix, ang, coef = [], [], []
        for wl, e in zip(lights.directions, lights.irradiance):
            ci = n @ wl
            lit = np.nonzero((ci > 0) & (wo_l[:, 2] > 0))[0]
            if lit.size == 0:
                continue
            wi_l = np.stack([t[lit] @ wl, b[lit] @ wl, ci[lit]], axis=-1)
            ang.append(np.stack(dirs_to_rusinkiewicz(wi_l, wo_l[lit]), axis=-1))
            pix.append(lit)
            coef.append(ci[lit, None] * e[None, :])
        self.pix = np.concatenate(pix) if pix else np.zeros(0, np.int64)
        self.angles = np.concatenate(ang) if ang else np.zeros((0, 3))
        self.coef = np.concatenate(coef) if coef else np.zeros((0, 3))
        self.n_pixels = int(self.sphere.mask.sum())

    @property
    def n_points(self) -> int:
        return int(self.pix.size)

    @property
    def mask(self) -> np.ndarray:
        return self.sphere.mask

    def render(self, brdf) -> np.ndarray:
        """(R, R, 3) linear HDR image of ``brdf(theta_h, theta_d, phi_d) -> (N, 3) f_r``."""
        f = np.asarray(brdf(self.angles[:, 0], self.angles[:, 1], self.angles[:, 2]), np.float64)
        f = np.nan_to_num(f, nan=0.0, posinf=0.0)
        out = np.zeros((self.n_pixels, 3))
        for c in range(3):
            out[:, c] = np.bincount(self.pix, weights=f[:, c] * self.coef[:, c], minlength=self.n_pixels)
        return self.sphere.image(out)


def thumbnail_png(image: np.ndarray, exposure: float) -> bytes:
    return png_bytes(tonemap(image, exposure))


def rendering_psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """PSNR of image ``b`` against reference ``a`` (linear HDR, peak = a's maximum) on the sphere."""
    return psnr(a, b, mask)
